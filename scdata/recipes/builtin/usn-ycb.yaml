# The YCB objects of USN's published list (Lundell et al. 2019, default_train_test_split.yaml,
# shipped byte for byte in scdata/recipes/data/), named as USN names them, with USN's split both
# as published (its leak of soft_scrub_2lb_4oz kept and recorded, its inverted 20/80 view ratio
# reproduced, no validation objects) and as corrected (the leaked object a holdout model only,
# 80/20 views, 2 validation objects).
#
# USN names objects by product (BigBIRD style); the YCB object set's current server names them
# by id. The map below is scdata's reading of the two (the id whose object is that product); four
# USN names have no object in the current release and are listed under `unavailable` (the splits
# record them as not built). Meshes: the Google 16k scans, `nontextured.ply`.
#
# The YCB server (ycb-benchmarks.s3.amazonaws.com) could not be reached where this recipe was
# written, so its archives are `unpinned`: the first download's sha256 is recorded and checked
# from then on (`scdata build usn-ycb --pin` writes them into a recipe file).
format: scdata-recipe
version: 1
mirrors:
  ycb: https://ycb-benchmarks.s3.amazonaws.com
name: usn-ycb
description: USN's YCB objects (14 of 18 available) with USN's split, as published and corrected
objects:
  - name: black_and_decker_lithium_drill_driver
    url: "{ycb}/data/google/035_power_drill_google_16k.tgz"
    sha256: unpinned
    member: 035_power_drill/google_16k/nontextured.ply
    source: ycb
  - name: brine_mini_soccer_ball
    url: "{ycb}/data/google/053_mini_soccer_ball_google_16k.tgz"
    sha256: unpinned
    member: 053_mini_soccer_ball/google_16k/nontextured.ply
    source: ycb
  - name: campbells_condensed_tomato_soup
    url: "{ycb}/data/google/005_tomato_soup_can_google_16k.tgz"
    sha256: unpinned
    member: 005_tomato_soup_can/google_16k/nontextured.ply
    source: ycb
  - name: domino_sugar_1lb
    url: "{ycb}/data/google/004_sugar_box_google_16k.tgz"
    sha256: unpinned
    member: 004_sugar_box/google_16k/nontextured.ply
    source: ycb
  - name: frenchs_classic_yellow_mustard_14oz
    url: "{ycb}/data/google/006_mustard_bottle_google_16k.tgz"
    sha256: unpinned
    member: 006_mustard_bottle/google_16k/nontextured.ply
    source: ycb
  - name: melissa_doug_farm_fresh_fruit_lemon
    url: "{ycb}/data/google/014_lemon_google_16k.tgz"
    sha256: unpinned
    member: 014_lemon/google_16k/nontextured.ply
    source: ycb
  - name: play_go_rainbow_stakin_cups_1_yellow
    url: "{ycb}/data/google/065-a_cups_google_16k.tgz"
    sha256: unpinned
    member: 065-a_cups/google_16k/nontextured.ply
    source: ycb
  - name: pringles_original
    url: "{ycb}/data/google/001_chips_can_google_16k.tgz"
    sha256: unpinned
    member: 001_chips_can/google_16k/nontextured.ply
    source: ycb
  - name: rubbermaid_ice_guard_pitcher_blue
    url: "{ycb}/data/google/019_pitcher_base_google_16k.tgz"
    sha256: unpinned
    member: 019_pitcher_base/google_16k/nontextured.ply
    source: ycb
  - name: soft_scrub_2lb_4oz
    url: "{ycb}/data/google/021_bleach_cleanser_google_16k.tgz"
    sha256: unpinned
    member: 021_bleach_cleanser/google_16k/nontextured.ply
    source: ycb
  - name: sponge_with_textured_cover
    url: "{ycb}/data/google/026_sponge_google_16k.tgz"
    sha256: unpinned
    member: 026_sponge/google_16k/nontextured.ply
    source: ycb
  - name: block_of_wood_6in
    url: "{ycb}/data/google/036_wood_block_google_16k.tgz"
    sha256: unpinned
    member: 036_wood_block/google_16k/nontextured.ply
    source: ycb
  - name: melissa_doug_farm_fresh_fruit_banana
    url: "{ycb}/data/google/011_banana_google_16k.tgz"
    sha256: unpinned
    member: 011_banana/google_16k/nontextured.ply
    source: ycb
  - name: play_go_rainbow_stakin_cups_2_orange
    url: "{ycb}/data/google/065-b_cups_google_16k.tgz"
    sha256: unpinned
    member: 065-b_cups/google_16k/nontextured.ply
    source: ycb
unavailable:
  - {name: clorox_disinfecting_wipes_35, reason: no object of this name in the YCB object set's current release}
  - {name: comet_lemon_fresh_bleach, reason: no object of this name in the YCB object set's current release}
  - {name: morton_salt_shaker, reason: no object of this name in the YCB object set's current release}
  - {name: cheerios_14oz, reason: no object of this name in the YCB object set's current release}
render:
  views: protocol
  renderer: auto
  seed: 0
  conventions: [varley, hyperpcr]
splits:
  as_published:
    list: builtin:usn_default_train_test_split.yaml
    groups: [ycb_objects]
    as_published: true
    train_view_fraction: 0.2
    seed: 0
  corrected:
    list: builtin:usn_default_train_test_split.yaml
    groups: [ycb_objects]
    correct: true
    train_view_fraction: 0.8
    n_val_objects: 2
    seed: 0
