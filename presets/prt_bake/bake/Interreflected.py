import bpy

bake = bpy.context.scene.prt.bake
bake.mode = 'INTERREFLECTED'
bake.degree = 2
bake.samples = 512
bake.bounces = 0
bake.plan = True
