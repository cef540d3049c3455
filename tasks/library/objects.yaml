# yaml-language-server: $schema=../schema/task.schema.json
# The study's five objects. Sizes in mm, masses in g (empty, before sugar or
# water is added). `shape_class` is what the top camera should call it.
# Shape kinds: cylinder, frustum, elliptic_cylinder, box, tapered_box, sphere, prism.
objects:
  plastic_cup:
    shape: {kind: frustum, top_diameter_mm: 95, bottom_diameter_mm: 53, height_mm: 125}
    empty_mass_g: 12
    material: polypropylene
    deformable: true
    shape_class: cylinder
  tea_cup:
    shape: {kind: cylinder, diameter_mm: 80, height_mm: 80}
    empty_mass_g: 260
    material: glazed_ceramic
    deformable: false
    shape_class: cylinder
  can:
    shape: {kind: cylinder, diameter_mm: 79, height_mm: 259}
    empty_mass_g: 45
    material: foil_plastic
    deformable: false
    shape_class: cylinder
  water_bottle:
    shape: {kind: elliptic_cylinder, width_mm: 73, depth_mm: 87, height_mm: 100}
    empty_mass_g: 18
    material: pet_plastic
    deformable: true
    shape_class: cylinder
  cube_box:
    # The box's opposite faces are not parallel: each side leans in by taper_deg.
    shape: {kind: tapered_box, size_mm: [80, 80, 80], taper_deg: 4}
    empty_mass_g: 140
    material: wood
    deformable: false
    shape_class: cuboid
