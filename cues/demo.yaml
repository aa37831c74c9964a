# The demo show: every field of the show schema in use (docs/show.md).
# Render it with:   showrender render cues/demo.yaml
# quick draft:      showrender render cues/demo.yaml --scale 0.5 --fog-steps 4
showrender: 1
name: demo
venue: ../venues/demo          # relative to this file; must stay inside the project folder
fps: 30
exposure_ev: -8                # stops applied before PNG/MP4 display (faces at ~1500 lux sit near mid-grey)
fog: {density: 0.03, albedo: 0.9, anisotropy: 0.3}

# Four moving spots over the stage, two moving washes on side stands,
# two RGBW floor cans upstage, two front spots. Universe 1, built-in profiles.
patch:
  - {fixture: spot1, profile: generic/moving-spot, mode: standard, universe: 1, address: 1, light: L1}
  - {fixture: spot2, profile: generic/moving-spot, mode: standard, universe: 1, address: 20, light: L2}
  - {fixture: spot3, profile: generic/moving-spot, mode: standard, universe: 1, address: 39, light: L3}
  - {fixture: spot4, profile: generic/moving-spot, mode: standard, universe: 1, address: 58, light: L4}
  - {fixture: washL, profile: generic/moving-wash, mode: standard, universe: 1, address: 77, light: L5,
     mounting: standing}
  - {fixture: washR, profile: generic/moving-wash, mode: standard, universe: 1, address: 89, light: L6,
     mounting: standing}
  - {fixture: canL, profile: generic/rgbw-par, mode: standard, universe: 1, address: 101, light: L7,
     mounting: standing}
  - {fixture: canR, profile: generic/rgbw-par, mode: standard, universe: 1, address: 105, light: L8,
     mounting: standing}
  # key light from the front-of-house truss (out of shot): without it no face is lit
  - {fixture: front1, profile: generic/moving-spot, mode: standard, universe: 1, address: 109, light: L21}
  - {fixture: front2, profile: generic/moving-spot, mode: standard, universe: 1, address: 128, light: L22}

# A programmed cue list (or, instead, `timeline: ../recordings/act1.showrec`).
# fade = up and down time; up/down override it for intensities rising/falling;
# move is the time of every other fading attribute (default: the up time).
# hold: seconds the cue stays after its fade; follow: the next cue goes this
# long after this cue's GO (auto-follow). Levels are physical (through each
# profile's inverse mapping) or raw DMX per channel (dmx: {offset: value}).
cues:
  # moves, colours and gobos are preset in black (cue 1), so the fades that
  # follow change intensity only: no live moves for `showrender check` to flag
  - {cue: 1, label: Preset, fade: 0, hold: 1,
     levels: {spot1: {intensity: 0, aim: DSC, zoom_deg: 24, gobo: star},
              spot2: {intensity: 0, aim: DSC, zoom_deg: 18, color: "#ff8000", gobo: breakup},
              spot3: {intensity: 0, aim: USC, zoom_deg: 18, gobo: rings},
              spot4: {intensity: 0, aim: DSC, zoom_deg: 24, gobo: star},
              washL: {intensity: 0, aim: SL, color: [0.5, 0.3, 0.15], zoom_deg: 30},
              washR: {intensity: 0, aim: SR, color: [0.5, 0.3, 0.15], zoom_deg: 30},
              front1: {intensity: 0, aim: DSC, zoom_deg: 12, color: [1.0, 0.9, 0.8]},
              front2: {intensity: 0, aim: DSC, zoom_deg: 12, color: [1.0, 0.9, 0.8]}}}
  - cue: 2
    label: Uplight
    fade: 1.5
    hold: 1
    levels:
      canL: {intensity: 0.5, color: [0.1, 0.15, 0.5]}
      canR: {intensity: 0.5, color: [0.1, 0.15, 0.5]}
      spot3: {intensity: 0.4}   # the drummer, so the stage is not dark
  - cue: 3
    label: Verse
    up: 2
    down: 1
    hold: 1.5
    levels:
      spot2: {intensity: 1}
      spot3: {intensity: 0.8}
      canL: {intensity: 0.2}
      canR: {intensity: 0.2}
  - cue: 3.5
    label: Sides in
    fade: 1
    follow: 2                   # goes on to cue 4 two seconds after its GO
    levels:
      washL: {intensity: 0.7}
      washR: {intensity: 0.7}
  - cue: 4
    label: Chorus
    fade: 1
    move: 2                     # spot2 travels for 2 s while intensities take 1 s
    delay: 0.5
    hold: 2
    levels:
      spot1: {intensity: 1}
      spot4: {intensity: 1}
      front1: {intensity: 0.8}
      front2: {intensity: 0.8}
      spot2: {aim: SR}          # a move the audience is meant to see: allowed below
  - cue: 5
    label: Blackout
    up: 0
    down: 1.5
    hold: 1
    levels:
      spot1: {intensity: 0}
      spot2: {intensity: 0}
      spot3: {intensity: 0}
      spot4: {intensity: 0}
      washL: {intensity: 0}
      washR: {intensity: 0}
      canL: {dmx: {1: 0, 2: 0, 3: 0, 4: 0}}   # raw DMX: R, G, B, W of the RGBW mode
      canR: {intensity: 0}
      front1: {intensity: 0}
      front2: {intensity: 0}

render:
  fog_steps: 8                 # ray-march steps inside each beam
  seed: 0                      # fog jitter; renders are deterministic
  min_hold_s: 0.5              # recordings: a state stable this long is a hold
  shutter_deg: 360             # exposure per frame (strobes are integrated over it)
  exr_compression: zip         # zip | zips | piz | dwaa | dwab | none (half float)
  previews: holds              # PNG previews beside the EXRs: holds (each hold's still) | all (every fade frame too) | none
  video: {codec: h264, crf: 18}  # h264 | hevc10 | prores
  caption: movie               # cue + timecode burnt in: movie | previews | both | none
  chunk_frames: 240            # longest transition rendered as one independent chunk
  cache_dtype: auto            # fixture contributions: auto (f32 on CPU, f16 on GPU) | float16 | float32
  motion_samples: 1            # sub-frame samples per moving frame: 4-8 blur moves and spins (and cost that much)

checks:
  marks: [{mark: DSC, min_lux: 300, cues: [4]}]
  overexposure: {max_clipped_fraction: 0.02}
  live_moves: {allow: [4]}     # cue 4's move of spot2 is part of the design
