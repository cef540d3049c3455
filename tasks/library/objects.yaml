# yaml-language-server: $schema=../schema/task.schema.json
# The study's five objects. Sizes in mm, masses in g (empty, before sugar or
# water is added). `shape_class` is what the top camera should call it.
# Shape kinds: cylinder, frustum, elliptic_cylinder, box, tapered_box, sphere, prism.
# `filling`: what the study added to raise the mass (sugar; water in the bottle) and
# the object's inner volume, from the outer size and the wall thickness in the comment.
# The full object is the heaviest the perturbation test can make it.
fillings:
  sugar: {density_g_per_ml: 0.85, source: "granulated sugar as poured, bulk density 0.80-0.90 g/ml"}
  water: {density_g_per_ml: 1.0, source: "water at room temperature"}
objects:
  plastic_cup:
    shape: {kind: frustum, top_diameter_mm: 95, bottom_diameter_mm: 53, height_mm: 125}
    empty_mass_g: 12
    material: polypropylene
    deformable: true
    shape_class: cylinder
    filling: {substance: sugar, capacity_ml: 533}   # 0.5 mm wall: frustum 94 / 52 mm x 124 mm
  tea_cup:
    shape: {kind: cylinder, diameter_mm: 80, height_mm: 80}
    empty_mass_g: 260
    material: glazed_ceramic
    deformable: false
    shape_class: cylinder
    filling: {substance: sugar, capacity_ml: 277}   # 5 mm wall, 8 mm base: 70 mm x 72 mm
  can:
    shape: {kind: cylinder, diameter_mm: 79, height_mm: 259}
    empty_mass_g: 45
    material: foil_plastic
    deformable: false
    shape_class: cylinder
    filling: {substance: sugar, capacity_ml: 1187}  # 1 mm wall, 2 mm base and lid: 77 mm x 255 mm
  water_bottle:
    shape: {kind: elliptic_cylinder, width_mm: 73, depth_mm: 87, height_mm: 100}
    empty_mass_g: 18
    material: pet_plastic
    deformable: true
    shape_class: cylinder
    filling: {substance: water, capacity_ml: 480}   # 0.3 mm wall, less the neck and cap: 499 ml outside
  cube_box:
    # The box's opposite faces are not parallel: each side leans in by taper_deg.
    shape: {kind: tapered_box, size_mm: [80, 80, 80], taper_deg: 4}
    empty_mass_g: 140
    material: wood
    deformable: false
    shape_class: cuboid
    filling: {substance: sugar, capacity_ml: 314}   # 6 mm boards: 68 mm cube inside
