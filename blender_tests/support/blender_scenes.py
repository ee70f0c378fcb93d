"""Scene set-up the Blender tests share."""

import math


def add_camera(bpy, location, rotation_deg, lens=35.0, size=(160, 120)):
    camera = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    bpy.context.scene.collection.objects.link(camera)
    bpy.context.scene.camera = camera
    camera.location = location
    camera.rotation_euler = tuple(math.radians(a) for a in rotation_deg)
    camera.data.lens = lens
    camera.data.clip_start = 1e-4
    render = bpy.context.scene.render
    render.resolution_x, render.resolution_y = size
    render.resolution_percentage = 100
    return camera
