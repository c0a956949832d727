"""The paper's 15 Mexican-Spanish visemes (Table 2), in order of mouth opening.

Table 2 lists 12 letter groups; E (e) and F (f) are plainly missing from it and are added here.
The 15th is W, the rounded /w/ glide of hu-/gu-/u+vowel ("huevo", "agua", "cuando"): Table 2 folds
u into O, but /w/ is more tightly rounded and protruded than /o/ and is common in Spanish.

Phoneme groups (phonemes, not letters — México's x is /x/ and goes to J):
  Neutral silence · A a · E e · I i, glide j · O o, u · W w · B.M.P b m p (v) · F f ·
  D.S.T d s t (c/z by seseo) · L l · N n ɲ · R ɾ r · J x (j, g+e/i) · K k g · CH.Y tʃ ʝ (ch ll y)
"""

# Canonical order of every report and basis: the rest pose, vowels, then consonants by place.
VISEMES: tuple[str, ...] = (
    "Neutral", "A", "E", "I", "O", "W", "B.M.P", "F", "D.S.T", "L", "N", "R", "J", "K", "CH.Y",
)
NEUTRAL = "Neutral"
