"""Prints Mitsuba 3 (scalar_rgb) bitmap and checkerboard lookups: the expected values of the
unit tests in src/texture/mod.rs. A development tool: pip install mitsuba numpy."""
import mitsuba as mi, numpy as np
mi.set_variant('scalar_rgb')
mi.set_log_level(mi.LogLevel.Error)
# 2x2 8-bit image: top-left red, top-right green, bottom-left blue, bottom-right white
a = np.array([[[255,0,0],[0,255,0]],[[0,0,255],[255,255,255]]], dtype=np.uint8)
mi.Bitmap(a).write('/tmp/t2.png')
for filt in ['nearest','bilinear']:
    t = mi.load_dict({'type':'bitmap','filename':'/tmp/t2.png','filter_type':filt})
    si = mi.SurfaceInteraction3f()
    for uv in [(0.25,0.25),(0.75,0.25),(0.25,0.75),(0.5,0.5),(0.1,0.9),(1.1,-0.2)]:
        si.uv = mi.Point2f(*uv)
        print(filt, uv, t.eval(si), t.eval_1(si))
    print('mean', t.mean())
t = mi.load_dict({'type':'bitmap','filename':'/tmp/t2.png','raw':True})
si.uv = mi.Point2f(0.25,0.25); print('raw', t.eval(si))
a = np.array([[[128,0,0,128]]], dtype=np.uint8)
mi.Bitmap(a, mi.Bitmap.PixelFormat.RGBA).write('/tmp/t1a.png')
t = mi.load_dict({'type':'bitmap','filename':'/tmp/t1a.png'})
print('rgba', t.eval(si), t.eval_1(si))
t = mi.load_dict({'type':'bitmap','filename':'/work/shared/scenes/real/bitterli-living-room/textures/leaf.png'})
print(t)
a = np.array([[[255,0,0]]], dtype=np.uint8)
mi.Bitmap(a).write('/tmp/t1r.png')
t = mi.load_dict({'type':'bitmap','filename':'/tmp/t1r.png'})
print('mean red', t.mean())
a = np.array([[[200],[50]]], dtype=np.uint8)
mi.Bitmap(a, mi.Bitmap.PixelFormat.Y).write('/tmp/t2g.png')
t = mi.load_dict({'type':'bitmap','filename':'/tmp/t2g.png','filter_type':'nearest'})
si = mi.SurfaceInteraction3f(); si.uv = mi.Point2f(0.25,0.5)
print('gray', t.eval(si), t.eval_1(si), t.mean())
a = np.array([[[255,0,0],[0,255,0]],[[0,0,255],[255,255,255]]], dtype=np.uint8)
mi.Bitmap(a).write('/tmp/t2.png')
t = mi.load_dict({'type':'bitmap','filename':'/tmp/t2.png','filter_type':'nearest','to_uv':mi.ScalarTransform4f().translate([0.5,0,0]).scale([2,1,1])})
si.uv = mi.Point2f(0.1,0.25); print('to_uv', t.eval(si))
for wm in ['clamp','mirror']:
  t = mi.load_dict({'type':'bitmap','filename':'/tmp/t2.png','filter_type':'nearest','wrap_mode':wm})
  for u in [1.2, 1.7, -0.2, -0.7, 2.2]:
    si.uv = mi.Point2f(u,0.25); print(wm, u, t.eval(si))
for uv in [(0.25,0.25),(0.75,0.25),(0.25,0.75),(0.75,0.75),(1.25,0.25),(-0.25,0.25)]:
    si.uv = mi.Point2f(*uv); print('checker', uv, t.eval(si))
print('checker mean', t.mean())
t = mi.load_dict({'type':'checkerboard','color0':{'type':'rgb','value':[0.1,0.2,0.3]},'color1':{'type':'rgb','value':[0.9,0.8,0.7]}})
for uv in [(0.25,0.25),(0.75,0.25),(0.25,0.75),(0.75,0.75),(1.25,0.25),(-0.25,0.25),(0.5,0.25)]:
    si.uv = mi.Point2f(*uv); print('checker', uv, t.eval(si), t.eval_1(si))
print('checker mean', t.mean())
t = mi.load_dict({'type':'checkerboard'})
si.uv = mi.Point2f(0.25,0.25); print('default', t.eval(si)); si.uv = mi.Point2f(0.75,0.25); print('default', t.eval(si))
