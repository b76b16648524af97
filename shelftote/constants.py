"""Numbers that several parts of shelftote share, defined once."""

# ARC 2017 affordance labels (label/NAME.png, label/NAME-RR.png)
AFFORDANCE_NEGATIVE = 0
AFFORDANCE_POSITIVE = 128
AFFORDANCE_UNLABELED = 255

# grasp angles: 16 rotations of the heightmap, 22.5 degrees apart
N_ROTATIONS = 16
ROTATION_STEP_DEG = 360 / N_ROTATIONS  # 22.5

# the APC 2016 object catalogue (objectNames.mat)
N_OBJECTS = 39

# label images: object ids 1..39, 0 background, this value unlabeled
LABEL_UNLABELED = 255

# simulation time step of every SAPIEN scene the generators build (s)
PHYSICS_STEP_S = 1 / 240
