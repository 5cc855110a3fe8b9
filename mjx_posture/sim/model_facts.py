"""Facts of the OpenSim ``gait14dof22musc`` model (osim-rl, 2017-03-20 release).

Every number here is a published model fact, typed in OpenSim's own frame and units
(metres, kilograms, radians unless noted; X forward, Y up, Z right). Only the right
leg is listed: the left leg is the mirror image (z -> -z), with identical muscle
parameters and mirrored joint axes, exactly as in the published file. The names of
both legs' bodies, coordinates and muscles, in the file's order, close the module.

The runtime (model, muscle, contact, physics, env) reads this module; the offline
tools in :mod:`mjx_posture.modeltools` write the MJCF from it and check it against
OpenSim.

Model credits (CC BY 3.0): Delp et al. 1990; Yamaguchi & Zajac 1989; Anderson & Pandy
1999/2001; Thelen, Seth, Anderson, Delp (gait2392/2354); reduced by Seth/Anderson
(gait9dof18); adjusted by Carmichael Ong. See README.md, "Model credits".
"""

from __future__ import annotations

GRAVITY = 9.80665  # m/s^2, along -Y (OpenSim up axis)
TOTAL_MASS = 75.1646  # kg; osim-rl hard-codes the same figure

# name: (mass kg, mass centre in body frame, (Ixx, Iyy, Izz) kg m^2; products are 0)
BODIES = {
    'pelvis': (11.777, (-0.0707, 0.0, 0.0), (0.1028, 0.0871, 0.0579)),
    'femur_r': (9.3014, (0.0, -0.17, 0.0), (0.1339, 0.0351, 0.1412)),
    'tibia_r': (3.7075, (0.0, -0.1867, 0.0), (0.0504, 0.0051, 0.0511)),
    'talus_r': (0.1, (0.0, 0.0, 0.0), (0.001, 0.001, 0.001)),
    'calcn_r': (1.25, (0.1, 0.03, 0.0), (0.0014, 0.0039, 0.0041)),
    'toes_r': (0.2166, (0.0346, 0.006, -0.0175), (0.0001, 0.0002, 0.0001)),
    'torso': (34.2366, (-0.03, 0.32, 0.0), (1.4745, 0.7555, 1.4314)),
    'head': (0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
}

# child: (parent, joint name, joint location in the parent frame); all joint frame
# orientations and child-side offsets are zero in this model.
JOINTS = {
    'pelvis': ('ground', 'ground_pelvis', (0.0, 0.0, 0.0)),
    'femur_r': ('pelvis', 'hip_r', (-0.0707, -0.0661, 0.0835)),
    'tibia_r': ('femur_r', 'knee_r', (0.0, 0.0, 0.0)),
    'talus_r': ('tibia_r', 'ankle_r', (0.0, -0.43, 0.0)),
    'calcn_r': ('talus_r', 'subtalar_r', (-0.04877, -0.04195, 0.00792)),
    'toes_r': ('calcn_r', 'mtp_r', (0.1788, -0.002, 0.00108)),
    'torso': ('pelvis', 'back', (-0.1007, 0.0815, 0.0)),
    'head': ('torso', 'back_0', (0.0, 0.55, 0.0)),
}
LUMBAR_EXTENSION = -0.0872665  # rad; the back joint is locked at -5 degrees

# Tibia translation in the femur frame as SimmSplines of knee_angle (knots, values).
KNEE_TX = ((-2.0944, -1.74533, -1.39626, -1.0472, -0.698132, -0.349066, -0.174533, 0.197344, 0.337395, 0.490178, 1.52146, 2.0944),
     (-0.0032, 0.00179, 0.00411, 0.0041, 0.00212, -0.001, -0.0031, -0.005227, -0.005435, -0.005574, -0.005435, -0.00525))
KNEE_TY = ((-2.0944, -1.22173, -0.523599, -0.349066, -0.174533, 0.159149, 2.0944),
     (-0.4226, -0.4082, -0.399, -0.3976, -0.3966, -0.395264, -0.396))

DEFAULT_PELVIS_HEIGHT = 0.94  # m, pelvis_ty of the default pose

# Thelen2003Muscle parameters: (Fmax N, l_opt m, l_slack m, pennation rad,
# FmaxTendonStrain, FmaxMuscleStrain, KshapePassive). Class defaults (OpenSim 4):
# FmaxMuscleStrain 0.6, KshapePassive 5.0.
MUSCLES = {
    'abd': (4460.290481, 0.0845, 0.053, 0.0, 0.049, 0.6, 5.0),
    'add': (3931.8, 0.087, 0.06, 0.08726646, 0.049, 0.6, 5.0),
    'hamstrings': (4105.465574, 0.069, 0.349, 0.26179939, 0.049, 0.8, 5.0),
    'bifemsh': (557.11475409836, 0.11, 0.117, 0.40142573, 0.049, 0.6, 5.0),
    'glut_max': (3337.583607, 0.157, 0.048, 0.0, 0.049, 0.6, 5.0),
    'iliopsoas': (2697.344262, 0.117, 0.13, 0.13962634, 0.049, 0.6, 5.0),
    'rect_fem': (2191.74098360656, 0.076, 0.346, 0.08726646, 0.049, 1.0, 9.0),
    'vasti': (9593.95082, 0.099, 0.102, 0.05235988, 0.049, 1.0, 9.0),
    'gastroc': (4690.57377, 0.051, 0.384, 0.29670597, 0.1, 0.6, 5.0),
    'soleus': (7924.996721, 0.044, 0.244, 0.43633231, 0.1, 0.6, 5.0),
    'tib_ant': (2116.818162, 0.068, 0.238, 0.08726646, 0.049, 0.6, 5.0),
}

THELEN_COMMON = dict(
    vmax=15.0,  # l_opt / s
    tau_act=0.01, tau_deact=0.04,  # s
    KshapeActive=0.45, Af=0.25, Flen=1.4, fv_extrap=0.95,
    min_activation=0.01, default_activation=0.05,
    max_pennation=1.4706289056333368,  # acos(0.1)
)

# Path points, origin to insertion. ("P", body, loc) fixed; ("C", body, loc, coordinate,
# (lo, hi)) conditional: active only while the coordinate is in [lo, hi];
# ("M", body, loc_at_q0, coordinate, x_spline, y_spline) moving: x and y follow
# SimmSplines of the coordinate (z is constant). Body and coordinate names drop the
# side suffix.
PATHS = {
    'abd': (
        ('P', 'pelvis', (-0.0855, 0.0445, 0.0766)),
        ('P', 'femur', (-0.0258, -0.0058, 0.0527)),
    ),
    'add': (
        ('P', 'pelvis', (-0.0732, -0.1174, 0.0255)),
        ('P', 'femur', (-0.0045, -0.1211, 0.0339)),
    ),
    'hamstrings': (
        ('P', 'pelvis', (-0.1192, -0.09747, 0.07151)),
        ('C', 'tibia', (-0.0348, -0.03519, -0.01891), 'knee_angle', (-0.558505, 0.174533)),
        ('P', 'tibia', (-0.027, -0.04771, -0.01957)),
    ),
    'bifemsh': (
        ('P', 'femur', (0.005, -0.2111, 0.0234)),
        ('P', 'tibia', (-0.0301, -0.036, 0.02943)),
        ('P', 'tibia', (-0.0234, -0.0563, 0.0343)),
    ),
    'glut_max': (
        ('P', 'pelvis', (-0.1349, 0.0176, 0.0563)),
        ('P', 'pelvis', (-0.1376, -0.052, 0.0914)),
        ('P', 'femur', (-0.0426, -0.053, 0.0293)),
        ('P', 'femur', (-0.0156, -0.1016, 0.0419)),
    ),
    'iliopsoas': (
        ('P', 'pelvis', (-0.0647, 0.0887, 0.0289)),
        ('P', 'pelvis', (-0.0238, -0.057, 0.0759)),
        ('C', 'pelvis', (-0.0288, -0.0805, 0.0816), 'hip_flexion', (-1.5708, 0.785398)),
        ('P', 'femur', (0.0016, -0.0507, 0.0038)),
        ('P', 'femur', (-0.0188, -0.0597, 0.0104)),
    ),
    'rect_fem': (
        ('P', 'pelvis', (-0.0295, -0.0311, 0.0968)),
        ('C', 'femur', (0.0334, -0.403, 0.0019), 'knee_angle', (-2.61799, -1.45997)),
        ('M', 'tibia', (0.0617576, 0.020984, 0.0014), 'knee_angle',
         ((-2.0944, -1.99997, -1.5708, -1.45752, -1.39626, -1.0472, -0.698132, -0.526391, -0.349066, -0.174533, 0.0, 0.00017453, 0.00034907, 0.0279253, 0.0872665, 0.174533, 2.0944),
     (0.0155805, 0.0179938, 0.0275081, 0.0296564, 0.0307615, 0.0365695, 0.0422074, 0.0450902, 0.048391, 0.0534299, 0.0617576, 0.0617669, 0.0617762, 0.0633083, 0.066994, 0.0733035, 0.0573481)),
         ((-2.0944, -1.99997, -1.5708, -1.45752, -1.39626, -1.0472, -0.698132, -0.526391, -0.349066, -0.174533, 0.0, 0.00017453, 0.00034907, 0.0279253, 0.0872665, 0.174533, 2.0944),
     (0.0234116, 0.0237613, 0.0251141, 0.0252795, 0.0253146, 0.0249184, 0.0242373, 0.0238447, 0.0234197, 0.0227644, 0.020984, 0.0209814, 0.0209788, 0.0205225, 0.0191754, 0.0159554, -0.0673774))),
    ),
    'vasti': (
        ('P', 'femur', (0.029, -0.1924, 0.031)),
        ('P', 'femur', (0.0335, -0.2084, 0.0285)),
        ('C', 'femur', (0.0343, -0.403, 0.0055), 'knee_angle', (-2.61799, -1.42)),
        ('M', 'tibia', (0.0554632, 0.0252923, 0.0018), 'knee_angle',
         ((-2.0944, -1.99997, -1.5708, -1.45752, -1.39626, -1.0472, -0.698132, -0.526391, -0.349066, -0.174533, 0.0, 0.00017453, 0.00034907, 0.0279253, 0.0872665, 0.174533, 2.0944),
     (0.0082733, 0.0106866, 0.0202042, 0.022353, 0.0234583, 0.0292715, 0.0349465, 0.037871, 0.0412569, 0.0465287, 0.0554632, 0.0554735, 0.0554837, 0.0571717, 0.061272, 0.0684368, 0.0648818)),
         ((-2.0944, -1.99997, -1.5708, -1.45752, -1.39626, -1.0472, -0.698132, -0.526391, -0.349066, -0.174533, 0.0, 0.00017453, 0.00034907, 0.0279253, 0.0872665, 0.174533, 2.0944),
     (0.025599, 0.0259487, 0.0273124, 0.0274796, 0.0275151, 0.0271363, 0.0265737, 0.0263073, 0.0261187, 0.0260129, 0.0252923, 0.0252911, 0.0252898, 0.0250526, 0.0242191, 0.0218288, -0.0685706))),
    ),
    'gastroc': (
        ('P', 'femur', (-0.019, -0.3929, -0.0235)),
        ('C', 'femur', (-0.03, -0.4022, -0.0258), 'knee_angle', (-0.785398, 0.174533)),
        ('P', 'calcn', (0.0, 0.031, -0.0053)),
    ),
    'soleus': (
        ('P', 'tibia', (-0.0024, -0.1533, 0.0071)),
        ('P', 'calcn', (0.0, 0.031, -0.0053)),
    ),
    'tib_ant': (
        ('P', 'tibia', (0.0179, -0.1624, 0.0115)),
        ('P', 'tibia', (0.0329, -0.3951, -0.0177)),
        ('P', 'calcn', (0.1166, 0.0178, -0.0305)),
    ),
}

# Passive joint limits (CoordinateLimitForce): coordinate: (lower deg, upper deg).
# Both legs; stiffness 20 N m/deg both sides, damping 0.25 N m s/deg, transition 10 deg.
LIMITS = {
    'hip_flexion': (-30.0, 120.0),
    'knee_angle': (-140.0, 0.0),
    'ankle_angle': (-40.0, 20.0),
    'hip_adduction': (-40.0, 30.0),
}
LIMIT_STIFFNESS_PER_DEG = 20.0
LIMIT_DAMPING_PER_DEG = 0.25
LIMIT_TRANSITION_DEG = 10.0

# Hunt-Crossley contact spheres: name: (body, location, radius). Ground is the plane y=0.
CONTACT_SPHERES = {
    'heel': ('calcn', (0.03, 0.02, 0.0), 0.05),
    'toe1': ('toes', (0.02, -0.005, -0.026), 0.025),
    'toe2': ('toes', (0.02, -0.005, 0.026), 0.025),
}
HUNT_CROSSLEY = dict(stiffness=5e5, dissipation=1.0, friction=0.8, transition_velocity=0.1)

# Names in the published file's order. Muscles: the right leg's, then the left's.
SIDES = ("r", "l")
MUSCLE_NAMES = tuple(f"{m}_{s}" for s in SIDES for m in MUSCLES)
# BodySet order (ground excluded).
BODY_NAMES = ("pelvis", "femur_r", "tibia_r", "talus_r", "calcn_r", "toes_r",
              "femur_l", "tibia_l", "talus_l", "calcn_l", "toes_l", "torso", "head")
# The 14 unlocked coordinates in OpenSim's CoordinateSet order.
COORDINATES = ("pelvis_tilt", "pelvis_list", "pelvis_rotation", "pelvis_tx", "pelvis_ty",
               "pelvis_tz", "hip_flexion_r", "hip_adduction_r", "knee_angle_r",
               "ankle_angle_r", "hip_flexion_l", "hip_adduction_l", "knee_angle_l",
               "ankle_angle_l")
