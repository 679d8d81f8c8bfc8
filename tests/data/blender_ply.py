# A mesh exported by Blender's own PLY exporter (binary and ASCII) and OBJ exporter, for
# tests/ply.rs:
#   blender -b --factory-startup --python tests/data/blender_ply.py -- OUTDIR
# Suzanne subdivided once (quads and triangles, smooth-shaded: the PLY carries nx ny nz and
# splits vertices by normal), in Blender's own axes for both exporters.
import sys

import bpy

out = sys.argv[sys.argv.index("--") + 1]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.mesh.primitive_monkey_add(size=2.0, location=(0.1, -0.2, 0.3))
monkey = bpy.context.active_object
mod = monkey.modifiers.new("subdivide", "SUBSURF")
mod.levels = 1
bpy.ops.object.shade_smooth()
bpy.ops.object.select_all(action="DESELECT")
monkey.select_set(True)
for ascii_, name in [(False, "monkey-binary.ply"), (True, "monkey-ascii.ply")]:
    bpy.ops.export_mesh.ply(
        filepath=f"{out}/{name}",
        use_ascii=ascii_,
        use_selection=True,
        use_mesh_modifiers=True,
        use_normals=True,
        use_uv_coords=True,
        use_colors=False,
        axis_forward="Y",
        axis_up="Z",
    )
bpy.ops.wm.obj_export(
    filepath=f"{out}/monkey.obj",
    export_selected_objects=True,
    apply_modifiers=True,
    export_normals=True,
    export_uv=False,
    export_materials=False,
    forward_axis="Y",
    up_axis="Z",
)
