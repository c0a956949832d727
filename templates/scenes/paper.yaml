# The paper's sentence (Martinez Lalalde et al. 2008, §5) on the sample head, at normal and half speed.
schema_version: 1
heads: {mara: ../../sample_heads/mara.glb}
defaults: {head: mara, language: es-MX, backend: rules, formats: [glb, usdc], basis: visemes, style: normal}
lines:
  - {id: hola, text: "Hola, ¿cómo estás?"}
  - {id: hola_lento, text: "Hola, ¿cómo estás?", rate: 0.5}
  - {id: hola_murmullo, text: "Hola, ¿cómo estás?", style: mumble}
