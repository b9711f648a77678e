import bpy

# A wider berth, harder pushes and a re-simulation check: the camera comes first
dodge = bpy.context.scene.camdodge.dodge
dodge.k = 4.0
dodge.camera_speed = 0.0
dodge.safety_radius = 0.5
dodge.mode = "CONE"
dodge.paper_bookkeeping = False
dodge.cap = 120.0
dodge.cap_mode = "ACCELERATION"
dodge.escape = "LEAST_PUSH"
dodge.cap_policy = "NEVER_HIT"
dodge.scale_by_mass = True
dodge.use_impact_point = False
dodge.edge_weights = (1.0, 1.0, 1.0, 1.0)
dodge.exit_shares = (0.0, 0.0, 0.0, 0.0)
dodge.danger_from = "AUTO"
dodge.actuator = "MOTORS"
dodge.verify = True
