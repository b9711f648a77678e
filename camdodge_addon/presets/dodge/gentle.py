import bpy

# Softer, later pushes: a smaller berth and cap, and the cap holds (a hit rather than a jolt)
dodge = bpy.context.scene.camdodge.dodge
dodge.k = 2.0
dodge.camera_speed = 0.0
dodge.safety_radius = 0.3
dodge.mode = "CONE"
dodge.paper_bookkeeping = False
dodge.cap = 30.0
dodge.cap_mode = "ACCELERATION"
dodge.escape = "LEAST_PUSH"
dodge.cap_policy = "STRICT"
dodge.scale_by_mass = True
dodge.use_impact_point = False
dodge.edge_weights = (1.0, 1.0, 1.0, 1.0)
dodge.exit_shares = (0.0, 0.0, 0.0, 0.0)
dodge.danger_from = "AUTO"
dodge.actuator = "MOTORS"
dodge.verify = False
