# A scene made in Blender and exported by Blender's own glTF exporter, for tests/gltf.rs:
#   blender -b --factory-startup --python tests/data/blender_scene.py -- OUT.glb
# A smooth red UV sphere (Principled BSDF), a flat-shaded Suzanne, a ground plane, a camera
# tracking the sphere, and one light of each punctual kind (point, spot with blend, sun).
# Blender's axes are z-up; the exporter turns them to glTF's y-up (x, z, -y).
import math
import sys

import bpy

out = sys.argv[sys.argv.index("--") + 1]
bpy.ops.wm.read_factory_settings(use_empty=True)

bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16, radius=1.0, location=(0, 0, 0))
sphere = bpy.context.active_object
bpy.ops.object.shade_smooth()
red = bpy.data.materials.new("Red")
red.use_nodes = True
bsdf = red.node_tree.nodes["Principled BSDF"]
bsdf.inputs["Base Color"].default_value = (0.8, 0.2, 0.1, 1)
bsdf.inputs["Roughness"].default_value = 0.4
bsdf.inputs["Metallic"].default_value = 0.0
sphere.data.materials.append(red)

bpy.ops.mesh.primitive_monkey_add(size=1.0, location=(2.5, 0, 0.3), rotation=(0, 0, math.radians(30)))
bpy.ops.mesh.primitive_plane_add(size=10, location=(0, 0, -1))

bpy.ops.object.camera_add(location=(6, -8, 4))
cam = bpy.context.active_object
track = cam.constraints.new("TRACK_TO")
track.target, track.track_axis, track.up_axis = sphere, "TRACK_NEGATIVE_Z", "UP_Y"
bpy.context.scene.camera = cam
bpy.context.scene.render.resolution_x = 960
bpy.context.scene.render.resolution_y = 540

bpy.ops.object.light_add(type="POINT", location=(4, -2, 5))
bpy.context.active_object.data.energy = 1000
bpy.ops.object.light_add(type="SPOT", location=(-3, -3, 6))
spot = bpy.context.active_object
spot.data.energy = 2000
spot.data.spot_size = math.radians(50)
spot.data.spot_blend = 0.3
track = spot.constraints.new("TRACK_TO")
track.target, track.track_axis, track.up_axis = sphere, "TRACK_NEGATIVE_Z", "UP_Y"
bpy.ops.object.light_add(type="SUN", location=(0, 0, 10), rotation=(math.radians(30), 0, math.radians(20)))
bpy.context.active_object.data.energy = 2

bpy.ops.export_scene.gltf(
    filepath=out, export_format="GLB", export_cameras=True, export_lights=True, export_apply=True
)
