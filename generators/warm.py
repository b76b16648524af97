"""Keep SAPIEN's render pipelines alive across scenes.

With Mesa's lavapipe, the first picture of a camera costs ~4 s (pipeline and shader creation) whenever no other
camera is alive; one camera kept in a small persistent scene makes later scenes' first pictures cheap."""

from __future__ import annotations

_KEEP = None


def keep_warm(width: int = 640, height: int = 480) -> None:
    global _KEEP
    if _KEEP is not None:
        return
    import sapien

    from .pictures import configure

    configure()  # before the first picture of the process: cameras keep the formats set then
    scene = sapien.Scene()
    cam = scene.add_camera("keep-warm", width, height, 1.0, 0.02, 5.0)
    scene.update_render()
    cam.take_picture()
    cam.get_picture("Color")
    _KEEP = (scene, cam)
