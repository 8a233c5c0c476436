# The SRSPM as built: its attachment points where a coordinate-measuring machine found them, each a few
# millimetres off the drawing (the hexagons of models/srspm.yaml; base points up to 17.5 mm off, 8.4 mm of
# it out of the base plane, platform points up to 8.2 mm off), and leg 3's cylinder carrying a cable
# chain (1.2 kg more, its centre of mass 10 cm further up). An example of a general geometry; the numbers
# are made up, not measured. Keys, units and sources: models/README.md.
name: srspm_as_built
mechanism: ups
description: the SRSPM with measured (example) attachment points and one heavier cylinder
source: "models/srspm.yaml with example as-built offsets (docs/geometry.md)"
gravity: 9.81
base:
  points:              # b_i, base frame [m]
    - [0.9793, -0.1445, -0.0007]
    - [0.9850, 0.1443, 0.0058]
    - [-0.3535, 0.9211, 0.0031]
    - [-0.6293, 0.7961, 0.0084]
    - [-0.6191, -0.7745, 0.0003]
    - [-0.3559, -0.9323, -0.0032]
platform:
  points:              # a_i, platform frame [m]; leg i joins b_i to a_i
    - [0.4333, -0.3864, 0.0003]
    - [0.4357, 0.3846, -0.0049]
    - [0.1116, 0.5672, -0.0030]
    - [-0.5477, 0.1863, -0.0020]
    - [-0.5539, -0.1813, 0.0030]
    - [0.1141, -0.5718, 0.0045]
  mass: 0.20339        # [kg]
  inertia: [1.17172, 1.17172, 2.34310]   # about the platform frame's origin, platform axes [kg m^2]
cylinder:              # first link, hinged at b_i
  mass: 11.3404        # [kg]
  length: 1.5          # [m]
  com: 0.75            # from b_i along the leg [m]
  inertia: [2.1272, 2.1272, 0.00173]     # about the COM, leg axes [kg m^2]
piston:                # second link, hinged at a_i
  mass: 1.15719        # [kg]
  length: 0.5          # [m]
  com: 0.25            # from a_i back along the leg [m]
  inertia: [0.02431, 0.02431, 0.00040]   # about the COM, leg axes [kg m^2]
bodies:                # leg by leg where the legs differ
  cylinder3:           # with its cable chain
    mass: 12.5404      # [kg]
    com: [0.0, 0.0, 0.85]                # from b_3, leg axes [m]
home: [0.0, 0.0, 1.1, 0.0, 0.0, 0.0]   # level reference pose [m, Gibbs]
workspace:
  centre: [0.0, 0.0, 1.1, 0.0, 0.0, 0.0]
  half_width: [0.5, 0.5, 0.5, 0.35, 0.35, 0.35]
limits:
  actuator: [0.5, 5.0]   # leg length [m]
  base_cone: null
  platform_cone: null
