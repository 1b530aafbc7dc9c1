"""The GUI test, run inside a Blender that has a window (``tests/gui/run_gui.sh`` starts it).

    blender --enable-event-simulate --window-geometry 0 0 1600 900 --python tests/gui/gui_session.py \\
        -- --zip dist/eye_servo-0.1.0.zip --out out/gui --result /tmp/.../result.json
    blender --background --python tests/gui/gui_session.py -- --prefs    # first: no splash screen

One generator drives the session from a ``bpy.app.timers`` callback: each ``yield`` gives the
window manager time (seconds) to handle the simulated events and redraw. It installs the built
zip as ``bl_ext.user_default.eye_servo``, builds the sample scene (``sample_scenes.humanoid``),
maximizes the 3D viewport, opens the sidebar on the Eye Servo tab, then clicks the panel's
buttons with ``window.event_simulate`` (Blender has no API for a button's position: the sidebar
is probed by hovering, and the hovered button is named by ``context.property`` or, for an
operator button, by ``ui.copy_python_command_button``, which copies its Python command).

Checks: each pick's stored ``desired`` against the clicked fraction of the camera frame (and
against the view ray through the clicked pixel, projected with ``world_to_camera_view``), the
frame rectangle the add-on computes against the frame found in a screenshot, the overlay's red
and green points in the screenshots, and after the panel's Bake: one key per frame on every
chain channel and the ball at its desired position. Each check prints ``gui: PASS|FAIL name:
detail``; the result file (JSON) lists them. A watchdog thread ends Blender if it hangs.
"""

import argparse
import importlib
import json
import math
import os
import subprocess
import sys
import threading
import time
import traceback

import bpy
import numpy as np
from bpy_extras import view3d_utils
from bpy_extras.object_utils import world_to_camera_view

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MODULE = "bl_ext.user_default.eye_servo"

# Where to pick (camera-view fractions) and how the viewport's camera view is zoomed and panned.
# The last pick is the frame centre: the bake then has to centre the ball.
PICKS = (
    ("default view", (0.3, 0.6), None),
    ("zoomed out, panned", (0.65, 0.4), (-12.0, (0.12, -0.08))),
    ("zoomed in, panned", (0.5, 0.5), (20.0, (-0.06, -0.08))),
)
DESIRED_RGB = (255, 26, 26)      # the overlay's colours (panels/overlay.py), 8 bit
CURRENT_RGB = (26, 255, 51)
# Blender draws the opaque passepartout around the frame with its edges rounded outwards (measured:
# the lit area starts up to 2 px before the exact frame, ends up to 1 px after it): 2 px for those edges.
EDGE_TOLERANCE = 2.0


def parse_args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    parser = argparse.ArgumentParser(prog="gui_session.py")
    parser.add_argument("--prefs", action="store_true", help="save preferences without the splash screen, then quit")
    parser.add_argument("--zip")
    parser.add_argument("--out")
    parser.add_argument("--result")
    parser.add_argument("--timeout", type=float, default=220.0, help="watchdog: end Blender after this many seconds")
    return parser.parse_args(argv)


class Results:
    def __init__(self, path):
        self.path = path
        self.checks = []
        self.info = {}
        self.started = time.monotonic()
        self.lock = threading.Lock()

    def check(self, name, ok, detail=""):
        ok = bool(ok)
        self.checks.append({"name": name, "ok": ok, "detail": str(detail)})
        print(f"gui: {'PASS' if ok else 'FAIL'} {name}: {detail}", flush=True)
        self.write(False, "running")               # what ran is kept if Blender is killed later
        return ok

    def write(self, finished, error=None):
        with self.lock:
            data = {"finished": finished, "error": error, "seconds": round(time.monotonic() - self.started, 1),
                    "checks": self.checks, "info": self.info}
            tmp = self.path + ".part"
            with open(tmp, "w") as handle:
                json.dump(data, handle, indent=1)
            os.replace(tmp, self.path)


# ---------------------------------------------------------------- window helpers

def window():
    return bpy.context.window_manager.windows[0]


def view_area():
    areas = [a for a in window().screen.areas if a.type == "VIEW_3D"]
    return max(areas, key=lambda a: a.width * a.height)


def region_of(area, kind):
    return next(r for r in area.regions if r.type == kind)


def override(area=None, region=None, **extra):
    area = area or view_area()
    return bpy.context.temp_override(window=window(), screen=window().screen, area=area,
                                     region=region or region_of(area, "WINDOW"), **extra)


def screenshot(path):
    """The whole X screen (Blender's own screenshot is black under Xvfb)."""
    subprocess.run(["import", "-window", "root", path], check=True)
    return path


def crop(path, out, x, y, width, height):
    """Crops a screenshot to a rectangle given in window coordinates (origin bottom-left)."""
    top = window().height - (y + height)
    subprocess.run(["magick", path, "-crop", f"{width}x{height}+{x}+{top}", "+repage", out], check=True)
    return out


def load_rgb(path):
    """The screenshot as uint8 (height, width, 3), row 0 at the bottom like window coordinates."""
    size = subprocess.run(["magick", "identify", "-format", "%w %h", path], check=True, capture_output=True, text=True)
    width, height = map(int, size.stdout.split())
    raw = subprocess.run(["magick", path, "-depth", "8", "rgb:-"], check=True, capture_output=True).stdout
    return np.frombuffer(raw, dtype=np.uint8).reshape(height, width, 3)[::-1]


def move(x, y):
    window().event_simulate("MOUSEMOVE", "NOTHING", x=int(x), y=int(y))


def click(x, y):
    """A generator: move, press, release the left button at window (x, y)."""
    move(x, y)
    yield 0.1
    window().event_simulate("LEFTMOUSE", "PRESS", x=int(x), y=int(y))
    yield 0.05
    window().event_simulate("LEFTMOUSE", "RELEASE", x=int(x), y=int(y))
    yield 0.1


def wait_until(condition, timeout, step=0.05):
    """A generator: yields until condition() is true; returns whether it became true."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if condition():
            return True
        yield step
    return bool(condition())


def stable(value, timeout=5.0, step=0.2):
    """A generator: returns value() once two readings step seconds apart agree (the region has
    been drawn with the new view: its matrices are set when it draws), or the last reading."""
    last = value()
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        yield step
        now = value()
        if now is not None and last is not None and tuple(map(float, now)) == tuple(map(float, last)):
            return now
        last = now
    return last


def hovered_button():
    """What the mouse is over in the sidebar: ('op', python command), ('prop', identifier) or None."""
    area = view_area()
    with override(area, region_of(area, "UI")):
        if bpy.ops.ui.copy_python_command_button.poll():
            bpy.ops.ui.copy_python_command_button()
            return ("op", bpy.context.window_manager.clipboard)
        prop = getattr(bpy.context, "property", None)
        if prop:
            return ("prop", prop[1])
    return None


def find_button(matches, x_fraction=0.5, step=6):
    """A generator: hovers down the sidebar at x_fraction of its width; returns the window (x, y)
    of the middle of the first button for which matches(hovered_button()) is true, or None."""
    ui = region_of(view_area(), "UI")
    x = ui.x + int(ui.width * x_fraction)
    run = []
    y = ui.y + ui.height - 4
    while y > ui.y + 2:
        move(x, y)
        yield 0.04
        found = hovered_button()
        if found is not None and matches(found):
            run.append(y)
        elif run:
            break
        y -= step
    move(x, ui.y + ui.height - 2)       # off the buttons again
    yield 0.05
    return (x, (run[0] + run[-1]) // 2) if run else None


def operator_button(prefix):
    return lambda found: found[0] == "op" and found[1].startswith(prefix)


# ---------------------------------------------------------------- measurements

def visible_rectangle(area):
    """(x0, y0, x1, y1) window pixels of the WINDOW region not covered by overlapping regions."""
    region = region_of(area, "WINDOW")
    x0, y0, x1, y1 = region.x, region.y, region.x + region.width, region.y + region.height
    for other in area.regions:
        if other.type == "WINDOW" or other.width <= 1 or other.height <= 1:
            continue
        if other.type in {"HEADER", "TOOL_HEADER"} and other.y > y0:
            y1 = min(y1, other.y)
        elif other.type == "UI" and other.x > x0:
            x1 = min(x1, other.x)
        elif other.type == "TOOLS":
            x0 = max(x0, other.x + other.width)
    return x0, y0, x1, y1


def _longest_run(flags):
    """(first, last + 1) of the longest run of True in a 1-D bool array, or None."""
    best, start = None, None
    for i, flag in enumerate(list(flags) + [False]):
        if flag and start is None:
            start = i
        elif not flag and start is not None:
            if best is None or i - start > best[1] - best[0]:
                best = (start, i)
            start = None
    return best


def frame_in_screenshot(image, visible, threshold=8):
    """The lit rectangle (left, bottom, right, top, window pixels) inside ``visible``: with the
    passepartout opaque, everything outside the camera frame is black (0, 0, 0)."""
    x0, y0, x1, y1 = visible
    lit = image[y0:y1, x0:x1].max(axis=2) > threshold
    columns = _longest_run(lit.mean(axis=0) > 0.25)
    if columns is None:
        return None
    rows = _longest_run(lit[:, columns[0]:columns[1]].mean(axis=1) > 0.5)
    if rows is None:
        return None
    columns = _longest_run(lit[rows[0]:rows[1]].mean(axis=0) > 0.5)
    if columns is None:
        return None
    return (x0 + columns[0], y0 + rows[0], x0 + columns[1], y0 + rows[1])


def colour_near(image, x, y, rgb, radius=1, tolerance=40):
    """True when most pixels within radius of window (x, y) have this colour."""
    xi, yi = int(np.floor(x)), int(np.floor(y))
    patch = image[yi - radius:yi + radius + 1, xi - radius:xi + radius + 1].astype(int)
    close = np.all(np.abs(patch - np.array(rgb)) <= tolerance, axis=2)
    return close.size > 0 and close.mean() > 0.5, patch[radius, radius].tolist() if patch.size else None


def colour_on(image, x, y, rgb, radius=2, tolerance=40):
    """True when a pixel within radius of window (x, y) has this colour (a line 2 px wide passes there)."""
    xi, yi = int(np.floor(x)), int(np.floor(y))
    patch = image[yi - radius:yi + radius + 1, xi - radius:xi + radius + 1].astype(int)
    close = np.all(np.abs(patch - np.array(rgb)) <= tolerance, axis=2)
    return bool(close.any()), patch[radius, radius].tolist() if patch.size else None


def ray_fraction(region, region_3d, scene, camera, point):
    """Camera-view fractions of the view ray through a region pixel (independent of the frame)."""
    origin = view3d_utils.region_2d_to_origin_3d(region, region_3d, point)
    direction = view3d_utils.region_2d_to_vector_3d(region, region_3d, point)
    seen = world_to_camera_view(scene, camera, origin + 2.0 * direction)
    return np.array([seen.x, seen.y])


def fcurves(obj):
    ad = obj.animation_data
    action = ad.action if ad else None
    if action is None:
        return []
    if getattr(action, "layers", None):          # layered actions (4.4+)
        return [fc for layer in action.layers for strip in layer.strips
                for fc in (strip.channelbag(ad.action_slot).fcurves if strip.channelbag(ad.action_slot) else [])]
    return list(action.fcurves)


# ---------------------------------------------------------------- the session

def session(args, results):
    check = results.check
    yield 0.5
    win = window()
    results.info["window"] = [win.x, win.y, win.width, win.height]
    probe = load_rgb(screenshot(os.path.join(args.out, "start.png")))
    check("screenshot matches the window", probe.shape[:2] == (win.height, win.width) and (win.x, win.y) == (0, 0),
          f"screen {probe.shape[1]}x{probe.shape[0]}, window {win.width}x{win.height} at ({win.x}, {win.y})")
    os.remove(os.path.join(args.out, "start.png"))

    # 1. Install the built zip (the extension used below is this one, not the repository).
    with override():
        installed = bpy.ops.extensions.package_install_files(filepath=args.zip, repo="user_default",
                                                            enable_on_install=True)
    module = importlib.import_module(MODULE)
    user_folder = os.environ.get("BLENDER_USER_RESOURCES", "")
    check("zip installed", installed == {"FINISHED"} and user_folder and module.__file__.startswith(user_folder)
          and bpy.types.EYE_SERVO_OT_pick_desired.__module__.startswith(MODULE),
          f"{installed}, {module.__file__}, operator from {bpy.types.EYE_SERVO_OT_pick_desired.__module__}")
    view = importlib.import_module(MODULE + ".addon.rig.view")
    viewport = importlib.import_module(MODULE + ".addon.viewport")

    # 2. The sample scene, set up through the installed add-on's operators.
    sys.path.insert(0, REPO)
    from sample_scenes.humanoid import add_eye_camera, build_tracking_scene
    scene = bpy.context.scene
    for obj in list(scene.objects):
        bpy.data.objects.remove(obj)
    with override():
        built = build_tracking_scene(scene)
        armature, ball = built.armature, built.ball
        camera = add_eye_camera(armature)
    camera.data.passepartout_alpha = 1.0          # outside the frame is black: the screenshot shows the frame
    for obj in scene.objects:
        obj.select_set(False)
    bpy.context.view_layer.objects.active = armature
    armature.select_set(True)
    armature.eye_servo.camera = camera
    with override(active_object=armature, object=armature):
        setup = bpy.ops.eye_servo.setup(eye_bone="eye", root_bone="abdomen")
        ball.select_set(True)
        added = bpy.ops.eye_servo.target_add(kind="POINT")
    ball.select_set(False)
    settings = armature.eye_servo
    target = settings.targets[settings.active_target] if len(settings.targets) else None
    check("scene set up", setup == {"FINISHED"} and added == {"FINISHED"} and target is not None
          and target.object == ball, f"setup {setup}, target_add {added}, {len(settings.targets)} target(s)")

    # 3. One big viewport, its sidebar on the Eye Servo tab.
    with override():
        bpy.ops.screen.screen_full_area()
    yield 0.3
    area = view_area()
    space = area.spaces.active
    space.show_region_ui = True
    space.show_region_toolbar = False
    space.overlay.show_text = False               # nothing but the scene inside the viewport
    space.show_gizmo = False
    area.tag_redraw()
    yield 0.3
    ui = region_of(area, "UI")
    ui.active_panel_category = "Eye Servo"        # Region.active_panel_category is writable (4.2+)
    area.tag_redraw()
    yield 0.5
    ui = region_of(area, "UI")
    check("sidebar on the Eye Servo tab", ui.active_panel_category == "Eye Servo" and ui.width > 100,
          f"tab {ui.active_panel_category!r}, sidebar {ui.width}x{ui.height} at ({ui.x}, {ui.y}); "
          f"viewport {area.width}x{area.height}")
    shot = screenshot(os.path.join(args.out, "panel.png"))
    crop(shot, os.path.join(args.out, "panel_sidebar.png"), ui.x, ui.y, ui.width, ui.height)

    # 4. Picks: the panel's Pick in Eye View button, then a click at a known point of the frame.
    region = region_of(area, "WINDOW")
    region_3d = space.region_3d

    def eye_frame(look_through=False):
        """A generator: the viewport redrawn (through the eye camera first when ``look_through``); returns
        the eye camera's frame in the region once it is stable (or None)."""
        if look_through:
            space.use_local_camera, space.camera = True, camera
            region_3d.view_perspective = "CAMERA"
        area.tag_redraw()
        yield 0.3
        return (yield from stable(lambda: view.camera_frame_in_region(region, region_3d, camera, scene)))
    for number, (name, fraction, zoom) in enumerate(PICKS, 1):
        button = yield from find_button(operator_button("bpy.ops.eye_servo.pick_desired("))
        if not check(f"pick {number} ({name}): Pick in Eye View button found", button is not None, button):
            continue
        before = tuple(target.desired)
        yield from click(*button)
        through = yield from wait_until(lambda: view.looks_through(space, scene, camera), 3.0)
        if not check(f"pick {number} ({name}): the viewport looks through the eye", through,
                     f"perspective {region_3d.view_perspective}, local camera {space.camera}"):
            continue
        if zoom is not None:
            region_3d.view_camera_zoom, region_3d.view_camera_offset = zoom[0], zoom[1]
        rectangle = yield from eye_frame()
        if not check(f"pick {number} ({name}): camera frame in the region", rectangle is not None,
                     rectangle and tuple(round(float(v), 1) for v in rectangle)):
            continue
        left, bottom, right, top = map(float, rectangle)
        width, height = right - left, top - bottom
        shot = screenshot(os.path.join(args.out, "overlay.png" if number == 1 else f"overlay_{number}.png"))
        image = load_rgb(shot)

        # The frame the add-on computes against the lit rectangle in the screenshot (edges in view).
        visible = visible_rectangle(area)
        found = frame_in_screenshot(image, visible)
        expected = (region.x + left, region.y + bottom, region.x + right, region.y + top)
        if found is None:
            check(f"pick {number} ({name}): frame in the screenshot", False, "no lit rectangle")
        else:
            inside = [i for i, e in enumerate(expected)
                      if visible[i % 2] + 3 <= e <= visible[2 + i % 2] - 3]
            errors = [abs(found[i] - expected[i]) for i in inside]
            results.info[f"pick {number} frame edge errors px"] = [round(e, 2) for e in errors]
            check(f"pick {number} ({name}): frame edges match the screenshot within {EDGE_TOLERANCE} px",
                  len(inside) >= 2 and max(errors) <= EDGE_TOLERANCE,
                  f"computed {tuple(round(e, 1) for e in expected)}, screenshot {found}, "
                  f"{len(inside)} edges in view, errors {[round(e, 2) for e in errors]} px")

        # The overlay: red desired point, green current point.
        desired_px = viewport.region_from_fraction(before, rectangle)
        seen = world_to_camera_view(scene, camera, ball.matrix_world.translation)
        current_px = viewport.region_from_fraction((seen.x, seen.y), rectangle)
        red, red_pixel = colour_near(image, region.x + desired_px[0], region.y + desired_px[1], DESIRED_RGB)
        green, green_pixel = colour_near(image, region.x + current_px[0], region.y + current_px[1], CURRENT_RGB)
        check(f"pick {number} ({name}): overlay shows the red desired point", red,
              f"at {np.round(desired_px, 1).tolist()} (desired {np.round(before, 3).tolist()}): pixel {red_pixel}")
        check(f"pick {number} ({name}): overlay shows the green current point", green,
              f"at {np.round(current_px, 1).tolist()}: pixel {green_pixel}")

        # The click.
        x = region.x + int(round(left + fraction[0] * width))
        y = region.y + int(round(bottom + fraction[1] * height))
        inside_view = visible[0] <= x < visible[2] and visible[1] <= y < visible[3]
        check(f"pick {number} ({name}): the point to click is in view", inside_view, (x, y))
        ray = ray_fraction(region, region_3d, scene, camera, (x - region.x, y - region.y))  # still the eye's view
        yield from click(x, y)
        done = yield from wait_until(lambda: not view.looks_through(space, scene, camera), 3.0)
        stored = np.array(target.desired)
        error_px = np.abs(stored - np.array(fraction)) * np.array([width, height])
        ray_px = np.abs(stored - ray) * np.array([width, height])
        results.info[f"pick {number} ({name})"] = {
            "fraction": fraction, "stored": stored.round(5).tolist(), "frame_px": [round(width, 1), round(height, 1)],
            "error_px": error_px.round(3).tolist(), "ray_error_px": ray_px.round(3).tolist(),
            "zoom": region_3d.view_camera_zoom, "offset": list(region_3d.view_camera_offset)}
        check(f"pick {number} ({name}): the pick ended and restored the view", done
              and region_3d.view_perspective != "CAMERA", f"perspective {region_3d.view_perspective}")
        check(f"pick {number} ({name}): desired matches the click within 1 px", np.all(error_px <= 1.0),
              f"stored {stored.round(4).tolist()} for {fraction}, frame {width:.0f}x{height:.0f} px, "
              f"error {error_px.round(3).tolist()} px")
        check(f"pick {number} ({name}): desired matches the view ray through the click within 1 px",
              np.all(ray_px <= 1.0), f"ray {ray.round(4).tolist()}, error {ray_px.round(3).tolist()} px")
    region_3d.view_camera_zoom, region_3d.view_camera_offset = 0.0, (0.0, 0.0)

    def start_pick(name):
        """A generator: the panel's Pick in Eye View pressed and the eye's view up; returns at(view
        fraction) -> window pixels (``at.size``: the frame's width and height in pixels), or None."""
        button = yield from find_button(operator_button("bpy.ops.eye_servo.pick_desired("))
        if not check(f"{name}: Pick in Eye View button found", button is not None, button):
            return None
        yield from click(*button)
        through = yield from wait_until(lambda: view.looks_through(space, scene, camera), 3.0)
        yield 0.3
        rectangle = yield from stable(lambda: view.camera_frame_in_region(region, region_3d, camera, scene))
        if not check(f"{name}: the viewport looks through the eye", through and rectangle is not None, rectangle):
            return None
        left, bottom, right, top = map(float, rectangle)

        def at(fraction):
            return (region.x + int(round(left + fraction[0] * (right - left))),
                    region.y + int(round(bottom + fraction[1] * (top - bottom))))
        at.size = (right - left, top - bottom)
        return at

    # 4b. A line (the ball On a Line): two clicks, the second held and dragged before its release.
    saved_desired = tuple(target.desired)
    target.relation = "ON_LINE"
    yield 0.3
    at = yield from start_pick("line pick")
    if at is not None:
        width, height = at.size
        first, second, dragged = (0.2, 0.3), (0.7, 0.55), (0.78, 0.64)
        yield from click(*at(first))                                       # the first point
        move(*at(second))
        yield 0.1
        window().event_simulate("LEFTMOUSE", "PRESS", x=at(second)[0], y=at(second)[1])
        yield 0.05
        move(*at(dragged))                                                 # held: dragged on
        yield 0.1
        window().event_simulate("LEFTMOUSE", "RELEASE", x=at(dragged)[0], y=at(dragged)[1])
        done = yield from wait_until(lambda: not view.looks_through(space, scene, camera), 3.0)
        stored = np.array(target.desired_line).reshape(2, 2)
        error_px = np.abs(stored - np.array([first, dragged])) * np.array([width, height])
        results.info["line pick"] = {"stored": stored.round(5).tolist(), "error_px": error_px.round(3).tolist()}
        check("line pick: ended and restored the view", done, f"perspective {region_3d.view_perspective}")
        check("line pick: the line's two points match the click and the drag's end within 1 px",
              np.all(error_px <= 1.0), f"stored {stored.round(4).tolist()}, error {error_px.round(3).tolist()} px")
        # the overlay draws it: red at the line's middle in the eye's view
        rectangle = yield from eye_frame(look_through=True)
        shot = screenshot(os.path.join(args.out, "line_overlay.png"))
        middle = viewport.region_from_fraction(stored.mean(axis=0), rectangle)
        red, pixel = colour_on(load_rgb(shot), region.x + middle[0], region.y + middle[1], DESIRED_RGB)
        check("line pick: the overlay draws the desired line in red", red,
              f"at {np.round(middle, 1).tolist()}: pixel {pixel}")
        region_3d.view_perspective = "PERSP"
    target.relation, target.desired = "AT", saved_desired
    yield 0.2

    # 4c. An ellipse (a CIRCLE target on a plate): press at its centre, drag out the long semi-axis.
    saved = (target.kind, target.object, tuple(target.desired_ellipse))
    plate = bpy.data.objects.new("Plate", bpy.data.meshes.new("Plate"))
    plate.data.from_pydata([(0.2 * math.cos(a), 0.0, 1.6 + 0.2 * math.sin(a)) for a in np.linspace(0, 6.28, 16, endpoint=False)],
                           [], [tuple(range(16))])
    scene.collection.objects.link(plate)
    plate.location = (0.0, -2.0, 0.0)
    target.kind, target.object = "CIRCLE", plate
    target.desired_ellipse = (0.1, 0.05, 0.0)
    yield 0.3
    at = yield from start_pick("ellipse pick")
    if at is not None:
        width, height = at.size
        centre, reach = (0.45, 0.55), (0.6, 0.65)
        (cx, cy), (rx, ry) = at(centre), at(reach)
        move(cx, cy)
        yield 0.1
        window().event_simulate("LEFTMOUSE", "PRESS", x=cx, y=cy)
        yield 0.05
        move((cx + rx) // 2, (cy + ry) // 2)
        yield 0.05
        move(rx, ry)
        yield 0.1
        window().event_simulate("LEFTMOUSE", "RELEASE", x=rx, y=ry)
        done = yield from wait_until(lambda: not view.looks_through(space, scene, camera), 3.0)
        dx, dy = (rx - cx), (ry - cy)                                  # pixels, y up
        major, minor, angle = target.desired_ellipse
        centre_px = np.abs(np.array(target.desired) - centre) * np.array([width, height])
        results.info["ellipse pick"] = {"desired": list(target.desired), "ellipse": [major, minor, angle]}
        check("ellipse pick: ended and restored the view", done, f"perspective {region_3d.view_perspective}")
        check("ellipse pick: the centre matches the press within 1 px", np.all(centre_px <= 1.0), centre_px.round(3).tolist())
        check("ellipse pick: the long semi-axis is the drag (length within 1 px, angle within 1 degree), "
              "the short one keeps its share", abs(major * width - math.hypot(dx, dy)) <= 1.0
              and abs(math.degrees(angle - math.atan2(dy, dx))) <= 1.0 and abs(minor / major - 0.5) < 1e-6,
              f"ellipse {round(major, 4), round(minor, 4), round(math.degrees(angle), 2)}, drag {dx, dy} px")
    target.kind, target.object, target.desired_ellipse = saved
    target.desired = saved_desired
    bpy.data.objects.remove(plate)
    yield 0.2

    # 5. Bake from the panel's button (the modal bake, progress in the status bar). Over 6000
    # frames: the bake is fast enough (about 150 us a frame on this rig) that a short range could
    # end within the first steps of the modal operator, before a poll sees it running.
    scene.frame_end = 6000
    ui = region_of(area, "UI")
    move(ui.x + ui.width // 2, ui.y + ui.height // 2)
    yield 0.05
    for _ in range(25):                            # the Bake panel is below the fold: scroll down
        window().event_simulate("WHEELDOWNMOUSE", "PRESS", x=ui.x + ui.width // 2, y=ui.y + ui.height // 2)
        yield 0.02
    yield 0.3
    button = yield from find_button(operator_button("bpy.ops.eye_servo.bake("), x_fraction=0.3)
    if check("bake: Bake Gaze button found", button is not None, button):
        started = time.monotonic()
        yield from click(*button)
        modal = yield from wait_until(lambda: any(m.bl_idname == "EYE_SERVO_OT_bake" for m in window().modal_operators)
                                      or bool(fcurves(armature)), 2.0, step=0.01)
        check("bake: runs as the modal operator (progress in the status bar)", modal and not fcurves(armature),
              f"running modal: {[m.bl_idname for m in window().modal_operators]}")
        finished = yield from wait_until(
            lambda: any(op.bl_idname == "EYE_SERVO_OT_bake" for op in bpy.context.window_manager.operators), 120.0)
        results.info["bake seconds"] = round(time.monotonic() - started, 2)
        check("bake: finished from the button", finished,
              f"{results.info['bake seconds']} s, status {settings.status!r}")
        curves = {(fc.data_path, fc.array_index): fc for fc in fcurves(armature)}
        frames = list(range(scene.frame_start, scene.frame_end + 1))
        wanted = [('pose.bones["neck"].rotation_quaternion', i) for i in range(4)] + \
            [(f'pose.bones["{bone}"].rotation_euler', i) for bone in ("abdomen", "spine", "eye") for i in range(3)]
        bad = []
        for key in wanted:
            fc = curves.get(key)
            keyed = [round(p.co.x) for p in fc.keyframe_points] if fc else None
            if keyed != frames:
                bad.append(f"{key[0]}[{key[1]}]: {'missing' if fc is None else f'{len(keyed)} keys'}")
        check("bake: one key per frame on every chain channel", not bad,
              f"{len(wanted)} channels, frames {frames[0]}-{frames[-1]}" + (f"; bad: {bad}" if bad else ""))
        scene.frame_set(scene.frame_end)
        seen = world_to_camera_view(scene, camera, ball.matrix_world.translation)
        offset = np.array([seen.x, seen.y]) - np.array(target.desired)
        results.info["ball offset at last frame"] = offset.round(6).tolist()
        check("bake: ball at the desired position at the last frame (within 1e-3)",
              np.all(np.abs(offset) <= 1e-3) and np.allclose(target.desired, (0.5, 0.5), atol=2e-3),
              f"frame {scene.frame_end}: ball at ({seen.x:.5f}, {seen.y:.5f}), desired "
              f"{np.round(target.desired, 4).tolist()}")

    # 6. The result: the sidebar (Bake, Status) and the eye view at the last frame.
    rectangle = yield from eye_frame(look_through=True)
    shot = screenshot(os.path.join(args.out, "baked.png"))
    image = load_rgb(shot)
    centre = viewport.region_from_fraction(target.desired, rectangle)
    seen = world_to_camera_view(scene, camera, ball.matrix_world.translation)
    current = viewport.region_from_fraction((seen.x, seen.y), rectangle)
    green, pixel = colour_near(image, region.x + current[0], region.y + current[1], CURRENT_RGB)
    check("baked: overlay's green point on the desired point", green and np.hypot(*(current - centre)) < 2.0,
          f"current {np.round(current, 1).tolist()}, desired {np.round(centre, 1).tolist()}, pixel {pixel}")
    crop(shot, os.path.join(args.out, "baked_sidebar.png"), ui.x, ui.y, ui.width, ui.height)


def main():
    args = parse_args()
    if args.prefs:
        bpy.context.preferences.view.show_splash = False
        bpy.ops.wm.save_userpref()
        print("gui: preferences saved without the splash screen")
        return
    os.makedirs(args.out, exist_ok=True)
    results = Results(args.result)
    results.write(False, "started")

    def watchdog():
        results.write(False, f"timed out after {args.timeout:.0f} s")
        print(f"gui: FAIL watchdog: Blender did not finish in {args.timeout:.0f} s", flush=True)
        os._exit(3)

    timer = threading.Timer(args.timeout, watchdog)
    timer.daemon = True
    timer.start()
    steps = session(args, results)

    def finish(error=None):
        timer.cancel()
        results.write(error is None, error)
        failed = sum(not c["ok"] for c in results.checks)
        print(f"gui: session {'ended' if error is None else 'stopped: ' + error} after "
              f"{time.monotonic() - results.started:.1f} s", flush=True)
        sys.stdout.flush()
        os._exit(0 if error is None and failed == 0 else 1)

    def tick():
        try:
            return next(steps)
        except StopIteration:
            finish()
        except Exception:
            traceback.print_exc()
            results.check("session ran without an exception", False, traceback.format_exc().strip().splitlines()[-1])
            finish("exception")
        return None

    bpy.app.timers.register(tick, first_interval=1.0)


main()
