# A short Mexican-Spanish scene at a café in Coyoacán: twenty lines for one speaker.
schema_version: 1
heads: {mara: ../../sample_heads/mara.glb}
defaults: {head: mara, language: es-MX, backend: rules, formats: [glb, usdc], fps: 60, basis: visemes, style: normal, rate: 1.0}
lines:
  - {id: c001, text: "Buenos días, ¿ya abrieron?"}
  - {id: c002, text: "¡Qué bueno! Un café de olla, por favor."}
  - {id: c003, text: "¿Tienen pan dulce? Me encantan las conchas."}
  - {id: c004, text: "Mejor dos, una de vainilla y otra de chocolate."}
  - {id: c005, text: "Vengo de Xochimilco, el tráfico estaba terrible."}
  - {id: c006, text: "Salí a las siete y media y llegué a las nueve."}
  - {id: c007, text: "¿Usted es de aquí o de Oaxaca?"}
  - {id: c008, text: "Mi abuela también era oaxaqueña, de Juchitán."}
  - {id: c009, text: "Hacía unos tamales de mole que no tienen comparación.", style: emphasis}
  - {id: c010, text: "Ay, perdón, se me cayó la cuchara."}
  - {id: c011, text: "No, no se preocupe, yo la levanto."}
  - {id: c012, text: "¿Cuánto le debo? ¿Aceptan tarjeta?"}
  - {id: c013, text: "Son ochenta y cinco pesos, ¿verdad?"}
  - {id: c014, text: "Aquí tiene cien, quédese con el cambio."}
  - {id: c015, text: "Muchas gracias, está muy rico todo."}
  - {id: c016, text: "Mañana regreso con mi hermano Guillermo."}
  - {id: c017, text: "Él siempre pide chilaquiles con huevo.", rate: 1.3}
  - {id: c018, text: "Bueno, ya me voy, que tengo junta a las diez."}
  - {id: c019, text: "mmm... no sé si llegue a tiempo", style: mumble}
  - {id: c020, text: "¡Hasta luego! Que le vaya muy bien."}
