# The demo venue: a concert stage seen from the front-of-house mix position.
#   showrender bake venues/demo/bake.yaml                      # 960x540, as committed
#   showrender bake venues/demo/bake.yaml --width 1920 --height 1080 --out /tmp/demo-hd
# World: Z up, metres, the audience looks along +Y; the deck top is z = 0.
# Scene files are made by scripts/make_demo_scene.py.
showrender-bake: 1
name: demo-stage
out: .                      # this folder: venues/demo

scene:
  xml: scene/stage.xml      # deck, risers, drum kit, keyboard, cyc, masking, trusses, booms, floor units
  meshes:                   # the performer stand-in, once per mark (scale, rotate about Z, translate)
    - {name: singer,    file: scene/figure.obj, material: sequins,  translate: [0.0, -0.6, 0.0]}
    - {name: guitarist, file: scene/figure.obj, material: red-vinyl, translate: [-3.2, 1.0, 0.0], rotate_z_deg: -15}
    - {name: bassist,   file: scene/figure.obj, material: denim,    translate: [3.2, 0.8, 0.0], rotate_z_deg: 15}
    - {name: drummer,   file: scene/figure.obj, material: white-tee, translate: [0.0, 3.75, 0.6], scale: 0.97}
    - {name: keys,      file: scene/figure.obj, material: denim,    translate: [4.4, 3.0, 0.4], rotate_z_deg: 10}

materials:
  sequins:   {type: metal, preset: Au, roughness: 0.3}             # glossy gold
  red-vinyl: {type: plastic, color: [0.55, 0.05, 0.04], roughness: 0.15}
  denim:     {type: diffuse, color: [0.12, 0.2, 0.42]}              # matte
  white-tee: {type: diffuse, color: [0.7, 0.7, 0.68]}

camera:
  position: [0.0, -13.0, 2.2]
  look_at: [0.0, 4.0, 4.3]
  up: [0, 0, 1]
  fov_deg: 64
  fov_axis: x
resolution: [960, 540]
spp: null                   # one sample at each pixel centre (exact, noise free)
indirect: false             # direct light only; --indirect adds bounces
# Distance maps (shadows inside beams in haze), one per fixture position. Half the
# default 2048x1024 for the committed demo: 2.0 MB instead of 4.5 MB for all 22, and a
# texel (0.35 degrees, 4 cm at 6 m) is still finer than a shaft's soft edge at 960x540.
shadow_maps: {resolution: [1024, 512]}

# Fixture positions (the lens of each unit), each baked with a 1000 cd point light.
lights:
  - {id: L1,  position: [-4.5, -0.5, 6.38], pass_intensity: 1000, notes: "spot, downstage truss"}
  - {id: L2,  position: [-1.5, -0.5, 6.38], pass_intensity: 1000, notes: "spot, downstage truss"}
  - {id: L3,  position: [1.5, -0.5, 6.38],  pass_intensity: 1000, notes: "spot, downstage truss"}
  - {id: L4,  position: [4.5, -0.5, 6.38],  pass_intensity: 1000, notes: "spot, downstage truss"}
  - {id: L5,  position: [-7.7, 1.6, 1.8],   pass_intensity: 1000, notes: "side light, stage-right boom"}
  - {id: L6,  position: [7.7, 1.6, 1.8],    pass_intensity: 1000, notes: "side light, stage-left boom"}
  - {id: L7,  position: [-3.0, 6.35, 0.2],  pass_intensity: 1000, notes: "cyc floor unit"}
  - {id: L8,  position: [3.0, 6.35, 0.2],   pass_intensity: 1000, notes: "cyc floor unit"}
  - {id: L9,  position: [-6.0, 5.5, 6.18],  pass_intensity: 1000, notes: "backlight, upstage truss"}
  - {id: L10, position: [-3.6, 5.5, 6.18],  pass_intensity: 1000, notes: "backlight, upstage truss"}
  - {id: L11, position: [-1.2, 5.5, 6.18],  pass_intensity: 1000, notes: "backlight, upstage truss"}
  - {id: L12, position: [1.2, 5.5, 6.18],   pass_intensity: 1000, notes: "backlight, upstage truss"}
  - {id: L13, position: [3.6, 5.5, 6.18],   pass_intensity: 1000, notes: "backlight, upstage truss"}
  - {id: L14, position: [6.0, 5.5, 6.18],   pass_intensity: 1000, notes: "backlight, upstage truss"}
  - {id: L15, position: [-7.0, -0.5, 6.38], pass_intensity: 1000, notes: "wash, downstage truss"}
  - {id: L16, position: [7.0, -0.5, 6.38],  pass_intensity: 1000, notes: "wash, downstage truss"}
  - {id: L17, position: [-6.0, 6.35, 0.2],  pass_intensity: 1000, notes: "cyc floor unit"}
  - {id: L18, position: [6.0, 6.35, 0.2],   pass_intensity: 1000, notes: "cyc floor unit"}
  - {id: L19, position: [-2.2, -1.7, 0.12], pass_intensity: 1000, notes: "floor unit, downstage lip"}
  - {id: L20, position: [2.2, -1.7, 0.12],  pass_intensity: 1000, notes: "floor unit, downstage lip"}
  - {id: L21, position: [-4.0, -14.0, 6.0], pass_intensity: 1000, notes: "front light, FOH truss (out of shot)"}
  - {id: L22, position: [4.0, -14.0, 6.0],  pass_intensity: 1000, notes: "front light, FOH truss (out of shot)"}

marks:
  - {name: DSC,  position: [0.0, -0.6, 0.0], radius: 0.6, height: 1.66}
  - {name: SR,   position: [-3.2, 1.0, 0.0], radius: 0.5, height: 1.66}
  - {name: SL,   position: [3.2, 0.8, 0.0],  radius: 0.5, height: 1.66}
  - {name: USC,  position: [0.0, 3.75, 0.6], radius: 0.5, height: 1.61}
  - {name: KEYS, position: [4.4, 3.0, 0.4],  radius: 0.5, height: 1.66}

gobos:
  rings: gobos/rings.png
  breakup: gobos/breakup.png
  star: gobos/star.png
