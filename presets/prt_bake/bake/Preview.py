import bpy

bake = bpy.context.scene.prt.bake
bake.mode = 'SHADOWED'
bake.degree = 2
bake.samples = 64
bake.plan = True
