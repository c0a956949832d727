"""The text front end's version, apart from its code: a bake's line hashes hold it (``batch.hashing``), so a change in
how text is read (numbers, abbreviations, the G2P) re-bakes the lines it may change, without the hashing importing
the front end itself."""

RULES = "2"  # 2: ordinals, degrees, money, Roman numerals after siglo…, letters of vowel-less words, typographic quotes
