# Where a phrase applies in a trained field (pvlff-query, pvlff-view; src/pvlff/inference/relevancy.py).
# vocabulary: a phrase is read through the vocabulary's prompts and matches where the field's
# most similar prompt is one it names, lerf where it names none (a synonym or a paraphrase finds
# what its name finds); lerf: LERF's relevancy against the canonical negatives alone
# (src/pvlff/inference/relevancy.py). Chosen on the dev rooms (benchmarks/phrase_queries.py,
# benchmarks/RESULTS.md)
rule: vocabulary
vocabulary:
  source: classes  # classes (the scene's class names), file or list, as pvlff-eval's prompts
  file: null
  words: []
  max: 1024
  # in units of the vocabulary's own spread of text similarities (std of its pairwise cosines),
  # so no cosine of a particular text encoder: a phrase names the prompts within own_margin of
  # its most similar prompt, if it is as close to that prompt as the prompt's nearest prompt of
  # another class is (less gate_margin) and closer than every negative
  own_margin: 0.25
  gate_margin: 0.0
negatives: [object, things, stuff, texture]  # LERF's canonical phrases
# what a cosine lead is measured in: 1 (raw cosines, as LERF) or scene (the spread of the scene's own
# similarities to the negatives, read from its points without labels, so no cosine of a particular
# teacher is in the rule: 0.019 on the dev rooms with the described stand-ins)
scale: scene
temperature: 10.0  # on cosine similarities (LERF: 1, which keeps relevancy within 0.35-0.65 for the margins seen here)
# lerf (and the vocabulary rule's fallback for a phrase naming no prompt): a point or pixel matches
# where its relevancy reaches this: 0.95 at temperature 10 on the scene's scale is a lead of 0.29
# spreads over every negative. Chosen on the dev rooms with the described stand-ins
# (benchmarks/phrase_queries.py on room-s0 and drawn-s200, benchmarks/RESULTS.md): phrases naming
# nothing in the room match 2.0% of the points at 0.95 (6.1% at most), 2.3% at 0.9, 3.1% at 0.7;
# against scale 1 and threshold 0.7 (the previous default, a cosine lead of 0.085): names and
# synonyms the same, paraphrases 0.32 against 0.28, parts 0.18 against 0.14, attributes 0.36
# against 0.39 (with the contrast)
threshold: 0.95
# the attribute contrast: a phrase holding an attribute word ("the red chair") matches only where the
# features are at least as similar to it as to the same phrase with each other word of its group
# ("the blue chair"). On the dev rooms with the described stand-ins it lifts attribute phrases from
# 0.23 to 0.38 IoU (room-s0) and from 0.21 to 0.35 (drawn-s200) and changes no other kind
# (benchmarks/RESULTS.md, "Phrase queries")
attribute_contrast: true
attributes:  # the words, by group
  colour: [red, orange, yellow, green, blue, purple, pink, brown, beige, white, grey, black]
  material: [wooden, fabric, metal, ceramic, stone, plastic, glass, leather, painted]
  size: [small, large]
