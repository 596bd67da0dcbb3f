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
scale: 1.0  # what a cosine lead is measured in: 1 (raw cosines, as LERF) or scene (the spread of the scene's own similarities to the negatives, read from its points without labels)
temperature: 10.0  # on cosine similarities (LERF: 1, which keeps relevancy within 0.35-0.65 for the margins seen here)
# lerf: a point or pixel matches where its relevancy reaches this: 0.7 at temperature 10 is a cosine
# lead of 0.085 over every negative. Chosen on the dev rooms with the default (realistic) teacher,
# whose cosines sit within a few hundredths (benchmarks/phrase_queries.py, benchmarks/RESULTS.md):
# class names match their class at IoU 0.60 on room-s0, where 0.95 (fitted to the clean
# stand-in's exact embeddings) matched nothing
threshold: 0.7
# the attribute contrast: a phrase holding an attribute word ("the red chair") matches only where the
# features are at least as similar to it as to the same phrase with each other word of its group
# ("the blue chair"). Off until the dev rooms show it helps (on room-s0 with the described stand-ins
# it lifted some colours and lost others: benchmarks/RESULTS.md, "Phrase queries")
attribute_contrast: false
attributes:  # the words, by group
  colour: [red, orange, yellow, green, blue, purple, pink, brown, beige, white, grey, black]
  material: [wooden, fabric, metal, ceramic, stone, plastic, glass, leather, painted]
  size: [small, large]
