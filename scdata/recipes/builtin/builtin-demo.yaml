# The data of `scdata demo`: the 15 built-in procedural objects at every 12th protocol view
# (61 views each), split with seed 0 and the default fractions. Render settings not named here
# are scdata's defaults, exactly as `scdata demo` uses them, so `scdata build builtin-demo`
# gives split files whose arrays equal the demo's (tests/recipes/test_builtin_recipes.py).
format: scdata-recipe
version: 1
name: builtin-demo
description: the demo data (15 built-in objects, 61 views each, seed 0)
objects:
  - {name: cracker_box, builtin: cracker_box}
  - {name: sugar_box, builtin: sugar_box}
  - {name: gelatin_box, builtin: gelatin_box}
  - {name: soup_can, builtin: soup_can}
  - {name: tall_can, builtin: tall_can}
  - {name: tuna_can, builtin: tuna_can}
  - {name: mustard_bottle, builtin: mustard_bottle}
  - {name: wine_bottle, builtin: wine_bottle}
  - {name: mug, builtin: mug}
  - {name: bowl, builtin: bowl}
  - {name: pitcher, builtin: pitcher}
  - {name: cup, builtin: cup}
  - {name: orange, builtin: orange}
  - {name: banana, builtin: banana}
  - {name: hammer, builtin: hammer}
render:
  views: every:12
  renderer: auto
  seed: 0
splits:
  default:
    seed: 0
