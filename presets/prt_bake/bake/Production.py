import bpy

bake = bpy.context.scene.prt.bake
bake.mode = 'SHADOWED'
bake.degree = 3
bake.samples = 1024
bake.plan = True
bake.target_error = 0.01
