# The protocol's YCB objects (the YCB objects of the published lists that the YCB object set
# still serves: 14 of 18; see usn-ycb.yaml for the names), named by YCB id, at the protocol's 726
# views with ground-truth grids of both published conventions (varley and hyperpcr), split by
# seed 0 with the protocol's fractions (25 % holdout models, 80/20 views, 4 validation objects).
#
# The YCB server could not be reached where this recipe was written: its archives are
# `unpinned` (first download's sha256 recorded and checked; `--pin` writes them into a recipe).
format: scdata-recipe
version: 1
mirrors:
  ycb: https://ycb-benchmarks.s3.amazonaws.com
name: ycb-protocol
description: the protocol's YCB objects by id, 726 views, varley + hyperpcr grids, seed split
objects:
  - name: 001_chips_can
    url: "{ycb}/data/google/001_chips_can_google_16k.tgz"
    sha256: unpinned
    member: 001_chips_can/google_16k/nontextured.ply
    source: ycb
  - name: 004_sugar_box
    url: "{ycb}/data/google/004_sugar_box_google_16k.tgz"
    sha256: unpinned
    member: 004_sugar_box/google_16k/nontextured.ply
    source: ycb
  - name: 005_tomato_soup_can
    url: "{ycb}/data/google/005_tomato_soup_can_google_16k.tgz"
    sha256: unpinned
    member: 005_tomato_soup_can/google_16k/nontextured.ply
    source: ycb
  - name: 006_mustard_bottle
    url: "{ycb}/data/google/006_mustard_bottle_google_16k.tgz"
    sha256: unpinned
    member: 006_mustard_bottle/google_16k/nontextured.ply
    source: ycb
  - name: 011_banana
    url: "{ycb}/data/google/011_banana_google_16k.tgz"
    sha256: unpinned
    member: 011_banana/google_16k/nontextured.ply
    source: ycb
  - name: 014_lemon
    url: "{ycb}/data/google/014_lemon_google_16k.tgz"
    sha256: unpinned
    member: 014_lemon/google_16k/nontextured.ply
    source: ycb
  - name: 019_pitcher_base
    url: "{ycb}/data/google/019_pitcher_base_google_16k.tgz"
    sha256: unpinned
    member: 019_pitcher_base/google_16k/nontextured.ply
    source: ycb
  - name: 021_bleach_cleanser
    url: "{ycb}/data/google/021_bleach_cleanser_google_16k.tgz"
    sha256: unpinned
    member: 021_bleach_cleanser/google_16k/nontextured.ply
    source: ycb
  - name: 026_sponge
    url: "{ycb}/data/google/026_sponge_google_16k.tgz"
    sha256: unpinned
    member: 026_sponge/google_16k/nontextured.ply
    source: ycb
  - name: 035_power_drill
    url: "{ycb}/data/google/035_power_drill_google_16k.tgz"
    sha256: unpinned
    member: 035_power_drill/google_16k/nontextured.ply
    source: ycb
  - name: 036_wood_block
    url: "{ycb}/data/google/036_wood_block_google_16k.tgz"
    sha256: unpinned
    member: 036_wood_block/google_16k/nontextured.ply
    source: ycb
  - name: 053_mini_soccer_ball
    url: "{ycb}/data/google/053_mini_soccer_ball_google_16k.tgz"
    sha256: unpinned
    member: 053_mini_soccer_ball/google_16k/nontextured.ply
    source: ycb
  - name: 065-a_cups
    url: "{ycb}/data/google/065-a_cups_google_16k.tgz"
    sha256: unpinned
    member: 065-a_cups/google_16k/nontextured.ply
    source: ycb
  - name: 065-b_cups
    url: "{ycb}/data/google/065-b_cups_google_16k.tgz"
    sha256: unpinned
    member: 065-b_cups/google_16k/nontextured.ply
    source: ycb
render:
  views: protocol
  renderer: auto
  seed: 0
  conventions: [varley, hyperpcr]
splits:
  default:
    seed: 0
    holdout_fraction: 0.25
    train_view_fraction: 0.8
    n_val_objects: 4
