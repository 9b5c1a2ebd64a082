"""The browser face of :mod:`.session`, built on viser: the posed robot (feet on the floor), its
markers, centre of mass and support polygon, a slider per joint, named poses and mirroring, foot
and hand handles solved by IK, numeric IK targets, a motion page player and editor, and the live
servo link. This module is the only one that imports viser."""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np

from ..ax12 import POSITION_MAX, POSITION_MIN, deg_from_position, position_from_deg
from ..errors import BioloidError, UsageError
from ..kinematics.transforms import invert
from ..scene.compose import Scene, compose, posed_world, skeleton_segments
from .session import MotionEditor, PoseSession, ServoLink

MM = 0.001  # the scene is in metres
#: where a new page looks from (metres, the floor frame: x forward, y left, z up)
CAMERA = {"position": (0.55, -0.42, 0.32), "look_at": (0.0, 0.0, 0.16), "fov_deg": 45.0}
GROUP_TOGGLES = {"frames": "Frames (report)", "joints": "Joint axes", "skeleton": "Skeleton"}


def _wxyz(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix ``(3, 3)``."""
    from ..scene.mjcf import quat_wxyz

    return np.asarray(quat_wxyz(R), dtype=np.float64)


def _matrix(wxyz, position_m) -> np.ndarray:
    w, x, y, z = (float(v) for v in wxyz)
    n = np.sqrt(w * w + x * x + y * y + z * z) or 1.0
    w, x, y, z = w / n, x / n, y / n, z / n
    T = np.eye(4)
    T[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    T[:3, 3] = np.asarray(position_m, dtype=np.float64) / MM
    return T


def _rgb(c) -> tuple[int, int, int]:
    return tuple(round(255 * v) for v in c)  # type: ignore[return-value]


class ViewerApp:
    """One viser server showing one :class:`PoseSession` (shared by every connected browser)."""

    def __init__(
        self,
        server,
        session: PoseSession,
        parts_dir: str | None = None,
        motion: str | None = None,
        port: str | None = None,
        baud: int = 1_000_000,
        notes: list[str] | None = None,
        open_bus=None,
    ) -> None:
        self.server = server
        self.s = session
        self.lock = threading.RLock()
        self._sync = False  # True while the server itself sets GUI values
        self._dragging: str | None = None
        self._frozen_view: np.ndarray | None = None
        self.editor: MotionEditor | None = None
        self.link: ServoLink | None = None
        self._open_bus = open_bus
        self._baud = baud
        self._playing = False
        self._teach = False
        self._closed = False
        self.parts_dir = parts_dir
        server.scene.set_up_direction("+z")
        cam = server.initial_camera
        cam.position, cam.look_at, cam.up = CAMERA["position"], CAMERA["look_at"], (0.0, 0.0, 1.0)
        cam.fov = np.radians(CAMERA["fov_deg"])
        self._build_scene()
        self._build_gui(port)
        for n in notes or []:
            self.say(n)
        if motion:
            self.open_motion(motion)
        if port:
            self.connect(port)
        self.refresh()
        self._ticker = threading.Thread(target=self._tick, name="viewer-tick", daemon=True)
        self._ticker.start()

    # -- the scene -------------------------------------------------------------------------------
    def _build_scene(self) -> None:
        sc = self.server.scene
        s = self.s
        self.scene: Scene = compose(s.robot, s.tree, s.q, self.parts_dir)
        for w in self.scene.warnings:
            self.say(w)
        sc.add_grid("/floor", width=0.8, height=0.8, cell_size=0.05, section_size=0.2, plane="xy")
        self.mesh_handles: dict[int, Any] = {}
        for k, n in enumerate(self.scene.nodes):
            if n.mesh is None or not len(n.mesh.faces):
                continue
            self.mesh_handles[k] = sc.add_mesh_simple(
                f"/robot/{n.group}/n{k}",
                vertices=np.asarray(n.mesh.vertices, dtype=np.float32) * MM,
                faces=np.asarray(n.mesh.faces, dtype=np.uint32),
                color=_rgb(self.scene.color_of(n)),
                flat_shading=False,
            )
        self.skeleton = sc.add_line_segments(
            "/markers/skeleton", np.zeros((1, 2, 3), np.float32), (30, 200, 60), thickness=0.003
        )
        self.com_ball = sc.add_icosphere("/markers/com", radius=0.008, color=(230, 30, 30))
        self.com_drop = sc.add_line_segments(
            "/markers/com_drop", np.zeros((1, 2, 3), np.float32), (230, 30, 30), thickness=0.002
        )
        self.polygon = sc.add_line_segments(
            "/markers/support", np.zeros((1, 2, 3), np.float32), (250, 160, 0), thickness=0.004
        )
        self.handles: dict[str, Any] = {}
        for frame, (_chain, with_rot) in self.s.handles.items():
            h = sc.add_transform_controls(
                f"/handles/{frame}", scale=0.07, disable_rotations=not with_rot, depth_test=False, line_width=3.0
            )
            h.on_update(lambda e, f=frame: self._handle_event(f, e))
            self.handles[frame] = h

    def T_view_world(self) -> np.ndarray:
        """The viewer's frame: the floor under the robot at this pose (mm); frozen during a drag."""
        if self._frozen_view is not None:
            return self._frozen_view
        return invert(self.s.T_world_ground())

    def refresh(self, skip_handle: str | None = None) -> None:
        """Redraw the robot, markers, handles and readouts at the session's pose."""
        with self.lock:
            s = self.s
            V = self.T_view_world()
            W = V @ posed_world(self.scene, s.tree, s.q)
            with self.server.atomic():
                for k, h in self.mesh_handles.items():
                    h.wxyz = _wxyz(W[k, :3, :3])
                    h.position = W[k, :3, 3] * MM
                seg = skeleton_segments(s.tree, s.q)
                if len(seg):
                    self.skeleton.points = ((seg @ V[:3, :3].T + V[:3, 3]) * MM).astype(np.float32)
                bal = s.balance()
                if bal is not None:
                    c = V[:3, :3] @ bal["com_world"] + V[:3, 3]
                    self.com_ball.position = c * MM
                    floor = c.copy()
                    floor[2] = 0.0
                    self.com_drop.points = (np.array([[c, floor]]) * MM).astype(np.float32)
                    poly = bal["polygon_world"] @ V[:3, :3].T + V[:3, 3]
                    if len(poly) >= 2:
                        loop = np.stack([poly, np.roll(poly, -1, axis=0)], axis=1)
                        loop[..., 2] = 0.5  # just above the floor
                        self.polygon.points = (loop * MM).astype(np.float32)
                F = s.frame_world(list(self.handles))
                for f, h in self.handles.items():
                    if f == skip_handle:
                        continue
                    T = V @ F[f]
                    h.wxyz = _wxyz(T[:3, :3])
                    h.position = T[:3, 3] * MM
            self._sync_sliders()
            self._show_readout()

    # -- the controls ----------------------------------------------------------------------------
    def _build_gui(self, port: str | None) -> None:
        gui = self.server.gui
        s = self.s
        gui.add_markdown("**bioloidctl view** — " + s.robot.name)
        self.status = gui.add_markdown("")
        self.readout = gui.add_markdown("")
        tabs = gui.add_tab_group()
        # pose
        with tabs.add_tab("Pose"):
            self.units = gui.add_dropdown("Slider units", ("degrees", "AX-12 units"), initial_value="degrees")
            self.units.on_update(lambda _e: self._units_changed())
            row = gui.add_button_group("Pose", ("init", "zero"))
            row.on_click(lambda e: self._apply(self.s.named(e.target.value)))
            mir = gui.add_button_group("Mirror", ("R→L", "L→R", "swap"))
            mir.on_click(
                lambda e: self._apply(self.s.mirror({"R→L": "r2l", "L→R": "l2r", "swap": "swap"}[e.target.value]))
            )
            self.sliders: dict[int, Any] = {}
            with gui.add_folder("Joints"):
                for j, mid in enumerate(s.ids):
                    lo, hi = s.limits[j]
                    sl = gui.add_slider(
                        slider_label(s.robot, mid), min=float(lo), max=float(hi), step=0.01, initial_value=float(s.q[j])
                    )
                    sl.on_update(lambda _e, m=mid: self._slider(m))
                    self.sliders[mid] = sl
        # IK
        with tabs.add_tab("IK"):
            self.show_handles = gui.add_checkbox("Foot and hand handles", True)
            self.show_handles.on_update(lambda _e: self._handles_visible())
            frames = tuple(
                f for f in ("r_foot", "l_foot", "r_ankle", "l_ankle", "r_hand", "l_hand") if f in s.tree.frames
            )
            self.ik_frame = gui.add_dropdown("Frame", frames or ("r_foot",))
            self.ik_ref = gui.add_text("Relative to", "")
            self.ik_pos = gui.add_vector3("Position (mm)", (0.0, 0.0, 0.0), step=0.1)
            self.ik_pry = gui.add_vector3("Pitch roll yaw (deg)", (0.0, 0.0, 0.0), step=0.1)
            self.ik_use_pry = gui.add_checkbox("Solve the orientation", True)
            fill = gui.add_button("Fill from the pose")
            fill.on_click(lambda _e: self._ik_fill())
            go = gui.add_button("Solve")
            go.on_click(lambda _e: self._ik_solve())
        # motion
        with tabs.add_tab("Motion"):
            self.mtn_path = gui.add_text("File", "")
            op = gui.add_button("Open")
            op.on_click(lambda _e: self.open_motion(self.mtn_path.value))
            self.page_pick = gui.add_dropdown("Page", ("—",))
            self.page_pick.on_update(lambda _e: self._page_changed())
            self.follow = gui.add_checkbox("Follow the page's links", False)
            self.follow.on_update(lambda _e: self._page_changed())
            self.play = gui.add_button("Play / pause")
            self.play.on_click(lambda _e: self._toggle_play())
            self.scrub = gui.add_slider("Time (s)", min=0.0, max=1.0, step=0.01, initial_value=0.0)
            self.scrub.on_update(lambda _e: self._scrubbed())
            self.step_no = gui.add_number("Step", 1, min=1, max=999, step=1)
            goto = gui.add_button_group("Key frame", ("◀ prev", "go to", "next ▶"))
            goto.on_click(lambda e: self._goto_step(e.target.value))
            edit = gui.add_button_group("Edit step", ("set from pose", "insert after", "delete"))
            edit.on_click(lambda e: self._edit_step(e.target.value))
            self.step_time = gui.add_number("New step time (s)", 0.4, min=0.072, max=2.04, step=0.008)
            self.save_path = gui.add_text("Save as", "")
            sv = gui.add_button("Save")
            sv.on_click(lambda _e: self._save())
        # servos
        with tabs.add_tab("Servos"):
            self.port = gui.add_text("Port", port or "sim://")
            cn = gui.add_button("Connect")
            cn.on_click(lambda _e: self.connect(self.port.value))
            self.live = gui.add_checkbox("Send the pose as it is edited", False)
            self.live.on_update(lambda _e: self._live_changed())
            self.move_s = gui.add_number("Move time (s)", 0.5, min=0.05, max=5.0, step=0.05)
            tq = gui.add_button_group("Torque", ("on", "off"))
            tq.on_click(lambda e: self._torque(e.target.value == "on"))
            self.teach = gui.add_checkbox("Teach mode (torque off, read the servos)", False)
            self.teach.on_update(lambda _e: self._teach_changed())
            rd = gui.add_button("Read present positions")
            rd.on_click(lambda _e: self._read_once())
            self.bus_state = gui.add_markdown("not connected")
        # scene toggles
        with gui.add_folder("Show", expand_by_default=False):
            self.toggles = {}
            for g, label in GROUP_TOGGLES.items():
                cb = gui.add_checkbox(label, True)
                cb.on_update(lambda _e, g=g: self._group_visible(g))
                self.toggles[g] = cb
            self.show_balance = gui.add_checkbox("Centre of mass and support", True)
            self.show_balance.on_update(lambda _e: self._balance_visible())

    def say(self, text: str) -> None:
        """The one-line status above the controls (also on stderr, for logs)."""
        import sys

        self.status.content = f"**{text}**" if text else ""
        if text:
            print(f"view: {text}", file=sys.stderr, flush=True)

    # pose
    def _apply(self, out) -> None:
        if out.message or not out.ok:
            self.say(out.message)
        if out.ok:
            self.refresh()
            self._send_live()

    def _slider(self, mid: int) -> None:
        if self._sync:
            return
        v = float(self.sliders[mid].value)
        out = self.s.set_units({mid: round(v)}) if self._in_units() else self.s.set_angles({mid: v})
        self._apply(out)

    def _in_units(self) -> bool:
        return self.units.value != "degrees"

    def _units_changed(self) -> None:
        with self.lock:
            self._sync = True
            try:
                for j, mid in enumerate(self.s.ids):
                    lo, hi = self.s.limits[j]
                    sl = self.sliders[mid]
                    if self._in_units():
                        a, b = position_from_deg(np.array([lo, hi]))
                        # a unit inside the limit at each end (the limits need not fall on units)
                        a = int(a) + (deg_from_position(int(a)) < lo - 1e-9)
                        b = int(b) - (deg_from_position(int(b)) > hi + 1e-9)
                        a, b = max(a, POSITION_MIN), min(b, POSITION_MAX)  # 150° is 1024: the servo's last is 1023
                        sl.min, sl.max, sl.step = float(a), float(b), 1.0
                    else:
                        sl.min, sl.max, sl.step = float(lo), float(hi), 0.01
            finally:
                self._sync = False
        self._sync_sliders()

    def _sync_sliders(self) -> None:
        self._sync = True
        try:
            units = self.s.units()
            for j, mid in enumerate(self.s.ids):
                self.sliders[mid].value = float(units[mid]) if self._in_units() else round(float(self.s.q[j]), 2)
        finally:
            self._sync = False

    def _show_readout(self) -> None:
        r = self.s.readout()
        lines = ["| frame | in | x | y | z | pitch | roll | yaw |", "|---|---|---|---|---|---|---|---|"]
        for name, fr in r["frames"].items():
            p, a = fr["position_mm"], fr["pry_deg"]
            lines.append(f"| {name} | {fr['relative_to']} | " + " | ".join(_one_decimal(v) for v in (*p, *a)) + " |")
        if "com_mm" in r:
            c = r["com_mm"]
            feet = "+".join(r["feet"]) or "none"
            lines.append("")
            lines.append(
                f"CoM (ground) {' '.join(map(_one_decimal, c[:3]))} mm · feet {feet} · "
                f"margin {_one_decimal(r['margin_mm'])} mm " + ("(stable)" if r["stable"] else "(**falls**)")
            )
        lines.append("")
        lines.append("positions " + " ".join(f"{m}:{p}" for m, p in r["positions"].items()))
        self.readout.content = "\n".join(lines)

    # handles
    def _handle_event(self, frame: str, e) -> None:
        phase = getattr(e, "phase", "update")
        if phase == "start":
            self._drag_start(frame)
        self._drag(frame, e.target)
        if phase == "end":
            self._drag_end(frame)

    def _drag_start(self, frame: str) -> None:
        self._dragging = frame
        self._frozen_view = self.T_view_world()

    def _drag(self, frame: str, h) -> None:
        if self._sync:
            return
        V = self.T_view_world()
        T_world = invert(V) @ _matrix(h.wxyz, h.position)
        out = self.s.drag(frame, T_world)
        if out.ok:
            self.say(out.message)
            self.refresh(skip_handle=frame)
            self._send_live()
        else:
            self.say(f"out of reach — {out.message}")

    def _drag_end(self, frame: str) -> None:
        self._dragging = None
        self._frozen_view = None
        self.refresh()  # the handle snaps to where the limb got; the robot back on its feet

    def _handles_visible(self) -> None:
        for h in self.handles.values():
            h.visible = bool(self.show_handles.value)

    def _ik_fill(self) -> None:
        f = self.ik_frame.value
        try:
            plan = self.s.plan(f, self.ik_ref.value.strip() or None)
        except BioloidError as exc:
            self.say(str(exc))
            return
        from ..kinematics import matrix_to_pry

        T = self.s.tree.relative([f], np.radians(self.s.q), plan.relative_to)[f][1]
        self.ik_pos.value = tuple(round(float(v), 3) for v in T[:3, 3])
        self.ik_pry.value = tuple(round(float(v), 3) for v in np.degrees(matrix_to_pry(T)))
        self.ik_ref.value = plan.relative_to

    def _ik_solve(self) -> None:
        out = self.s.solve_numbers(
            self.ik_frame.value,
            list(self.ik_pos.value),
            list(self.ik_pry.value) if self.ik_use_pry.value else None,
            self.ik_ref.value.strip() or None,
        )
        self._apply(out)

    # motion
    def open_motion(self, path: str) -> None:
        try:
            self.editor = MotionEditor(self.s.robot, path)
        except (BioloidError, OSError) as exc:
            self.say(f"cannot open {path}: {exc}")
            return
        self.mtn_path.value = str(path)
        self.save_path.value = str(path)
        pages = self.editor.pages()
        opts = tuple(f"{n} {name}".strip() for n, name, _k in pages) or ("—",)
        self._sync = True
        try:
            self.page_pick.options = opts
            self.page_pick.value = opts[0]
        finally:
            self._sync = False
        total = len(self.editor.motion.pages)
        self.say(f"opened {path}: {total} pages ({len(pages)} with steps or a name)")
        self._page_changed()

    def page_number(self) -> int | None:
        v = self.page_pick.value
        return int(v.split()[0]) if v and v[0].isdigit() else None

    def select_page(self, number: int) -> None:
        """Pick a page by number (as the dropdown does)."""
        for o in self.page_pick.options:
            if o.split()[0] == str(number):
                self.page_pick.value = o
                return
        self.say(f"no page {number} with steps")

    def _page_changed(self) -> None:
        if self._sync or self.editor is None:
            return
        n = self.page_number()
        if n is None:
            return
        try:
            self.editor.select(n, bool(self.follow.value), start_deg=self.s.q)
        except BioloidError as exc:
            self.say(str(exc))
            return
        self._playing = False
        self._sync = True
        try:
            self.scrub.max = max(self.editor.duration_s, 0.01)
            self.scrub.value = 0.0
        finally:
            self._sync = False
        p = self.editor.page(n)
        self.say(f"page {n} {p.name.strip()}: {len(p.steps)} steps, {self.editor.duration_s:.2f} s")
        self._show_time(0.0)

    def _show_time(self, t: float) -> None:
        if self.editor is None or not len(self.editor.times):
            return
        q, step = self.editor.at(t)
        self._show_motion_pose(q, f"t = {t:.2f} s, step {step}")
        self._sync = True
        try:
            self.step_no.value = step
        finally:
            self._sync = False

    def _show_motion_pose(self, q: np.ndarray, what: str) -> None:
        out = self.s.set_pose(q)
        if not out.ok:  # a page may hold a pose beyond the model's limits: show it, say so
            from ..model.pose import limit_violations

            self.s.q = np.asarray(q, dtype=np.float64).copy()
            v = limit_violations(self.s.robot, self.s.q)
            self.say(f"{what}: beyond the limits ({v[0].message()}); not sent to servos")
        self.refresh()
        if out.ok:
            self._send_live()

    def _scrubbed(self) -> None:
        if self._sync:
            return
        self._playing = False
        self._show_time(float(self.scrub.value))

    def _toggle_play(self) -> None:
        if self.editor is None:
            self.say("open a motion file first")
            return
        self._playing = not self._playing
        if self._playing and float(self.scrub.value) >= self.editor.duration_s - 1e-6:
            # from the start again, the first move from the pose shown now (as on the robot)
            self.editor.select(self.editor.page_no, start_deg=self.s.q)
            self._sync = True
            self.scrub.max = max(self.editor.duration_s, 0.01)
            self.scrub.value = 0.0
            self._sync = False
        self._play_t0 = time.monotonic() - float(self.scrub.value)

    def _goto_step(self, which: str) -> None:
        if self.editor is None:
            self.say("open a motion file first")
            return
        p = self.editor.page()
        k = int(self.step_no.value) + {"◀ prev": -1, "go to": 0, "next ▶": 1}[which]
        k = min(max(k, 1), max(len(p.steps), 1))
        try:
            t = self.editor.key_time(k)
            q = self.editor.key_frame(k)
        except BioloidError as exc:
            self.say(str(exc))
            return
        self._playing = False
        self._sync = True
        try:
            self.step_no.value = k
            self.scrub.value = min(t, float(self.scrub.max))
        finally:
            self._sync = False
        self._show_motion_pose(q, f"page {p.number} step {k}")
        self.say(f"page {p.number} step {k} of {len(p.steps)}")

    def _edit_step(self, what: str) -> None:
        if self.editor is None:
            self.say("open a motion file first")
            return
        k = int(self.step_no.value)
        try:
            if what == "set from pose":
                msg = self.editor.set_step(k, self.s.q)
            elif what == "insert after":
                msg = self.editor.insert_step(k, self.s.q, float(self.step_time.value))
                k += 1
            else:
                msg = self.editor.delete_step(k)
                k = max(1, k - 1)
        except BioloidError as exc:
            self.say(str(exc))
            return
        self._sync = True
        try:
            self.scrub.max = max(self.editor.duration_s, 0.01)
            self.step_no.value = k
        finally:
            self._sync = False
        self.say(msg + " (not saved yet)")

    def _save(self) -> None:
        if self.editor is None:
            self.say("open a motion file first")
            return
        try:
            out = self.editor.save(self.save_path.value.strip() or None)
        except (BioloidError, OSError) as exc:
            self.say(f"not saved: {exc}")
            return
        self.say(f"saved {out}")

    # servos
    def connect(self, port: str) -> None:
        if self.link is not None:
            self.link.close()
            self.link = None
        try:
            bus = self._open_bus(port, self._baud)
            self.link = ServoLink(bus, self.s.robot, move_s=float(self.move_s.value))
        except (BioloidError, OSError) as exc:
            self.say(f"servos: {port}: {exc}")
            self.bus_state.content = f"not connected ({port})"
            return
        self.port.value = port
        self.say(f"servos: {port}: ids {', '.join(map(str, self.link.ids))}")
        self._show_bus()

    def _live_changed(self) -> None:
        if self.live.value:
            if self.link is None:
                self.say("connect to the servos first")
                self.live.value = False
                return
            if self._teach:
                self.teach.value = False
            self._send_live()

    def _send_live(self) -> None:
        if self.link is None or not self.live.value or self._teach:
            return
        self.link.move_s = float(self.move_s.value)
        err = self.link.send(dict(zip(self.s.ids, map(float, self.s.q))))
        if err:
            self.say(f"servos: {err}")

    def _torque(self, on: bool) -> None:
        if self.link is None:
            self.say("connect to the servos first")
            return
        try:
            self.link.torque(on)
        except BioloidError as exc:
            self.say(f"servos: {exc}")
            return
        self.say(f"torque {'on' if on else 'off'} on ids {', '.join(map(str, self.link.ids))}")
        self._show_bus()

    def _teach_changed(self) -> None:
        if self.link is None:
            if self.teach.value:
                self.say("connect to the servos first")
                self.teach.value = False
            return
        self._teach = bool(self.teach.value)
        if self._teach:
            self.live.value = False
            self._torque(False)
            self.say("teach mode: torque OFF — hold the robot; the sliders follow the servos")

    def _read_once(self) -> None:
        if self.link is None:
            self.say("connect to the servos first")
            return
        try:
            ang = self.link.read_angles()
        except BioloidError as exc:
            self.say(f"servos: {exc}")
            return
        out = self.s.set_angles(ang)
        if not out.ok:
            self.say(f"servos: present pose {out.message}")
            return
        self.refresh()

    def _show_bus(self) -> None:
        if self.link is None:
            return
        try:
            st = self.link.states()
        except BioloidError as exc:
            self.bus_state.content = f"bus error: {exc}"
            return
        off = [i for i, v in st.items() if not v["torque"]]
        lines = [
            "**torque OFF on ids " + ", ".join(map(str, off)) + "**" if off else "torque on everywhere",
            "",
            "| id | torque | goal | present | °C | errors |",
            "|---|---|---|---|---|---|",
        ]
        for i, v in st.items():
            lines.append(
                f"| {i} | {'on' if v['torque'] else 'off'} | {v['goal']} | {v['position']} | {v['temperature_c']} | "
                f"{', '.join(v['errors']) or '—'} |"
            )
        if self.link.last_error:
            lines.insert(0, f"**last send refused:** {self.link.last_error}")
        self.bus_state.content = "\n".join(lines)

    # markers
    def _group_visible(self, group: str) -> None:
        on = bool(self.toggles[group].value)
        for k, h in self.mesh_handles.items():
            if self.scene.nodes[k].group == group:
                h.visible = on
        if group == "skeleton":
            self.skeleton.visible = on

    def _balance_visible(self) -> None:
        on = bool(self.show_balance.value)
        for h in (self.com_ball, self.com_drop, self.polygon):
            h.visible = on

    # the clock: playback and teach mode
    def close(self) -> None:
        """Stop the clock and let go of the bus (the server is the caller's to stop)."""
        self._closed = True
        self._ticker.join(timeout=2)
        if self.link is not None:
            self.link.close()
            self.link = None

    def _tick(self) -> None:
        last_bus = 0.0
        while not self._closed:
            time.sleep(0.04)
            try:
                if self._playing and self.editor is not None:
                    t = time.monotonic() - self._play_t0
                    if t >= self.editor.duration_s:
                        t, self._playing = self.editor.duration_s, False
                    self._sync = True
                    try:
                        self.scrub.value = round(t, 2)
                    finally:
                        self._sync = False
                    self._show_time(t)
                now = time.monotonic()
                if self.link is not None and now - last_bus > (0.2 if self._teach else 1.0):
                    last_bus = now
                    if self._teach:
                        self._read_once()
                    self._show_bus()
            except Exception as exc:  # the page must stay up whatever a callback hits
                self.say(f"error: {exc}")


def check_host(host: str) -> None:
    """Raise :class:`UsageError` (``--host``) unless this machine can serve on ``host``: it must
    resolve, and a socket must bind to it (on any free port)."""
    import errno
    import socket

    try:
        infos = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise UsageError(
            f"{host!r} is not an address or a name this machine resolves ({exc})", where="--host"
        ) from None
    problems = []
    for family, kind, proto, _name, addr in infos:
        try:
            with socket.socket(family, kind, proto) as s:
                s.bind(addr)
            return
        except OSError as exc:
            if exc.errno == errno.EADDRNOTAVAIL:
                problems.append(f"{addr[0]} is not an address of this machine")
            else:
                problems.append(f"{addr[0]}: {exc.strerror or exc}")
    raise UsageError(
        f"cannot serve on {host}: {'; '.join(dict.fromkeys(problems))} (use 127.0.0.1, or 0.0.0.0 for every interface)",
        where="--host",
    )


def slider_label(robot, motor_id: int) -> str:
    """A joint slider's label: the servo id and the joint's name (``id 13 r_knee``)."""
    from ..scene.links import joint_name

    name = joint_name(robot, motor_id)
    return f"id {motor_id}" if name == f"joint_{motor_id}" else f"id {motor_id} {name}"


def serve(
    session: PoseSession,
    host: str = "127.0.0.1",
    http_port: int = 8080,
    parts_dir: str | None = None,
    motion: str | None = None,
    port: str | None = None,
    baud: int = 1_000_000,
    notes: list[str] | None = None,
    open_bus=None,
):
    """Start the server (returns ``(server, app)``; the caller keeps the process alive).

    ``host`` is checked first (:func:`check_host`): viser takes every bind error for a port in
    use and tries the next one without end."""
    import contextlib
    import io
    import sys

    import rich
    import viser

    check_host(host)
    # viser reports through rich's global console ("Server stopped", from its own thread, at
    # any time): none of it is data, so that console writes to stderr in this process
    rich.get_console().file = sys.stderr
    with contextlib.redirect_stdout(io.StringIO()):  # viser's banner is not data
        server = viser.ViserServer(host=host, port=http_port, verbose=False)
    server.gui.configure_theme(control_width="large", show_logo=False)
    app = ViewerApp(server, session, parts_dir, motion, port, baud, notes, open_bus)
    return server, app


__all__ = ["ViewerApp", "serve", "CAMERA"]


def _one_decimal(v: float) -> str:
    """``v`` to one decimal, never ``-0.0`` (a value that rounds to zero is 0.0)."""
    t = f"{v:.1f}"
    return "0.0" if t == "-0.0" else t
