"""What the tabletop environments share (`PushGrasp-v0`, `Toss-v0`): a SAPIEN scene with a static table under
a rectangular workspace, a fixed RGB-D camera looking straight down at it, the heightmap observation
(`shelftote.heightmap`, the order-free rule: each cell's highest point; row = y, column = x, not flipped),
rigid objects from meshes (collision by their CoACD convex parts), and the gripper (`generators.envs.gripper`:
a guarded, force-limited top-down grasp, a push with the closed fingers, a throw that opens at the release).

A subclass sets `workspace` ((x0, x1), (y0, y1), (z0, z1)) in meters, `pixel_m`, `intrinsics`, `table_half`
(the table's half size, its top at z = 0 centred under the workspace), `collision_cache` (a folder name under
the shelftote cache) and `cfg` (with camera_height_m, sensor, max_opening_m, grip_force_n, finger_speed_m_s,
descent_force_n, lift_m)."""

from __future__ import annotations

import time

import numpy as np

from shelftote.constants import PHYSICS_STEP_S as DT

# 1/s: angular damping of the objects at rest on the table or in the bin, for the rolling resistance PhysX does
# not have (without it a lone ball, rod or cylinder rolls on for ever); a thrown object flies undamped
ROLLING_DAMPING = 10.0


def heightmap_spec(workspace, pixel_m: float):
    from shelftote.heightmap import HeightmapSpec

    (x0, x1), (y0, y1), (z0, z1) = workspace
    return HeightmapSpec(origin=(x0, y0, z0), nx=int(round((x1 - x0) / pixel_m)), ny=int(round((y1 - y0) / pixel_m)),
                         pixel_m=pixel_m, max_height_m=z1 - z0, pad_rows=0, pad_cols=0, min_component_px=0, flip=False)


def pixel_to_world(workspace, pixel_m: float, y: float, x: float) -> tuple[float, float]:
    """The workspace point at the centre of heightmap pixel (y, x) (cell j spans x0 + (j + 1) * pixel +- half a
    pixel: shelftote.heightmap's round rule)."""
    (x0, _), (y0, _), _ = workspace
    return x0 + (x + 1) * pixel_m, y0 + (y + 1) * pixel_m


def world_to_pixel(workspace, pixel_m: float, px: float, py: float) -> tuple[int, int]:
    (x0, _), (y0, _), _ = workspace
    return int(round((py - y0) / pixel_m)) - 1, int(round((px - x0) / pixel_m)) - 1


class Tabletop:
    workspace: tuple
    pixel_m: float
    intrinsics = None
    table_half: tuple = (0.5, 0.5, 0.05)
    collision_cache = "tabletop-collision"

    def environment(self) -> dict:
        """What a log or a trained policy records of the environment (its configuration and version)."""
        return self.cfg.to_json()

    # --- reset, in hooks named by when they run (as ManiSkill names its own) ----------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Gymnasium's reset, through the hooks a subclass fills in, in this order:

        1. `_configure_episode(options)`: the episode's options read and checked, before anything is built;
        2. `_load_scene()`: a fresh SAPIEN scene (`_new_scene`: the table and the camera) and its static parts;
        3. `_initialize_episode(options)`: the objects placed and settled, the episode's counters reset; returns
           the info dict;
        4. `_get_obs()`: the observation (`self.obs`).

        The random state is seeded (`_reset_rng`) between 1 and 2."""
        if hasattr(super(), "reset"):  # gymnasium.Env's, where gymnasium is installed
            super().reset(seed=seed)
        options = options or {}
        self._configure_episode(options)
        self.rng = self._reset_rng(seed)
        self._load_scene()
        info = self._initialize_episode(options)
        self.obs = self._get_obs()
        return self.obs, info

    def _configure_episode(self, options: dict) -> None:
        """Read and check the episode's `options` (nothing built yet)."""

    def _load_scene(self) -> None:
        """A fresh scene with the static parts (the default: the table and the camera)."""
        self._new_scene()

    def _initialize_episode(self, options: dict) -> dict:
        raise NotImplementedError

    # --- scene ------------------------------------------------------------------------------------------------

    def _new_scene(self):
        """A fresh scene: the table and the camera (`self.camera`, `self.cam_to_world`)."""
        import sapien

        from generators.pictures import add_camera, set_view
        from generators.warm import keep_warm

        keep_warm()
        scene = sapien.Scene()
        scene.set_timestep(DT)
        scene.set_ambient_light([0.45] * 3)
        scene.add_directional_light([0.2, 0.3, -1.0], [0.7] * 3)
        b = scene.create_actor_builder()
        b.add_box_collision(half_size=self.table_half)
        b.add_box_visual(half_size=self.table_half,
                         material=sapien.render.RenderMaterial(base_color=[0.35, 0.35, 0.38, 1], roughness=0.9))
        (x0, x1), (y0, y1), _ = self.workspace
        b.build_static(name="table").set_pose(sapien.Pose([(x0 + x1) / 2, (y0 + y1) / 2, -self.table_half[2]]))
        cam = add_camera(scene, "top", self.intrinsics)
        T = np.eye(4)
        T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking down: camera z = world -z
        T[:3, 3] = [(x0 + x1) / 2, (y0 + y1) / 2, self.cfg.camera_height_m]
        set_view(cam, T)
        self.scene, self.camera, self.cam_to_world = scene, cam, T
        self._gripper = None
        return scene

    def _physics_step(self) -> None:
        t = time.perf_counter()
        self.scene.step()
        self.physics_s += time.perf_counter() - t  # the engine's own share of a step (benchmarks/*_speed.py)
        self.physics_steps += 1

    def _settle(self, seconds: float) -> None:
        """Step up to `seconds`, stopping early once every object is still."""
        import sapien

        for k in range(int(seconds / DT)):
            self._physics_step()
            if k % 24 == 23 and k > 120:
                still = True
                for e in self.objects:
                    rb = e.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)
                    if np.linalg.norm(rb.linear_velocity) > 2e-3 or np.linalg.norm(rb.angular_velocity) > 2e-2:
                        still = False
                        break
                if still:
                    return

    def _build_object(self, name: str, vertices: np.ndarray, faces: np.ndarray, visual_path: str | None, pose,
                      color, density: float):
        """A dynamic actor: collision from the mesh's convex parts, the visual from `visual_path` (else the mesh)."""
        import sapien

        from generators.collision import convex_part_files, mesh_file
        from shelftote.paths import cache_dir

        b = self.scene.create_actor_builder()
        mat = sapien.render.RenderMaterial(base_color=[*color, 1.0], roughness=0.6)
        for part in convex_part_files(vertices, faces, cache_dir() / self.collision_cache):
            b.add_convex_collision_from_file(str(part), density=density)
        if visual_path is None:
            visual_path = str(mesh_file(vertices, faces, cache_dir() / self.collision_cache))
        b.add_visual_from_file(str(visual_path), material=mat)
        e = b.build(name=name)
        e.set_pose(sapien.Pose(np.asarray(pose, np.float64)))
        e.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent).set_angular_damping(ROLLING_DAMPING)
        return e

    # --- observation ------------------------------------------------------------------------------------------

    def heightmap_spec(self):
        return heightmap_spec(self.workspace, self.pixel_m)

    @classmethod
    def _check_render_mode(cls, render_mode: str | None) -> str | None:
        if render_mode is not None and render_mode not in cls.metadata["render_modes"]:
            from shelftote.errors import InputError

            raise InputError(None, f"render_mode must be one of {cls.metadata['render_modes']} or None, "
                                   f"got {render_mode!r}")
        return render_mode

    def _reset_rng(self, seed: int | None) -> np.random.Generator:
        """The episode's random state, as Gymnasium's reset defines it: a seed starts it afresh; without one the
        environment goes on from where its last seeded state left off (a fresh one the first time)."""
        if seed is not None or getattr(self, "rng", None) is None:
            return np.random.default_rng(seed)
        return self.rng

    def render(self):
        """With render_mode "rgb_array": the camera's last color image (HxWx3 uint8), before the heightmap."""
        if self.render_mode != "rgb_array":
            return None
        return None if getattr(self, "_camera_rgb", None) is None else self._camera_rgb.copy()

    def _get_obs(self) -> dict:
        from shelftote.heightmap import heightmap

        from generators.pictures import convert_pictures, fetch_pictures

        self.scene.update_render()
        self.camera.take_picture()
        pic = convert_pictures(fetch_pictures(self.camera))
        self._camera_rgb = pic["color"]
        depth = pic["depth"]
        if self.cfg.sensor:
            from generators.sensor import SensorConfig, apply_depth_model

            depth = apply_depth_model(depth, self.intrinsics, None, self.rng, SensorConfig(), None)
        view = {"color": pic["color"], "depth_m": depth, "intrinsics": self.intrinsics, "cam_to_world": self.cam_to_world}
        color, height = heightmap([view], self.heightmap_spec(), rule="highest")
        return {"color": color, "depth": height}

    def pixel_to_world(self, y: float, x: float) -> tuple[float, float]:
        return pixel_to_world(self.workspace, self.pixel_m, y, x)

    def world_to_pixel(self, px: float, py: float) -> tuple[int, int]:
        return world_to_pixel(self.workspace, self.pixel_m, px, py)

    def _surface(self, y: int, x: int, half_px: int = 0) -> float:
        """The highest point of the last heightmap within `half_px` of (y, x), in world z."""
        d = self.obs["depth"]
        r0, r1 = max(y - half_px, 0), min(y + half_px + 1, d.shape[0])
        c0, c1 = max(x - half_px, 0), min(x + half_px + 1, d.shape[1])
        return float(d[r0:r1, c0:c1].max()) + self.workspace[2][0]

    # --- the gripper ------------------------------------------------------------------------------------------

    def gripper_spec(self):
        from .gripper import GripperSpec

        c = self.cfg
        return GripperSpec(max_opening_m=c.max_opening_m, grip_force_n=c.grip_force_n, lift_m=c.lift_m,
                           descent_force_n=c.descent_force_n, finger_speed_m_s=c.finger_speed_m_s)

    def gripper(self):
        """The gripper in this scene (`generators.envs.gripper.Gripper`), loaded on first use."""
        if self._gripper is None:
            from .gripper import Gripper

            self._gripper = Gripper(self.scene, self.gripper_spec(), self._physics_step)
        return self._gripper

    def _park(self) -> None:
        if self._gripper is not None:
            self._gripper.park()

    def _top_down_grasp(self, p_xy, direction, tip_z: float) -> tuple[bool, int | None, float]:
        """`Gripper.top_down_grasp` over this scene's objects; the hand is left holding what it took."""
        return self.gripper().top_down_grasp(p_xy, direction, tip_z, self.objects)
