"""Drawing of planar link chains with pygame (the optional ``render`` extra)."""

from __future__ import annotations

import os
from collections.abc import Sequence

import gymnasium as gym
import numpy as np
from gymnasium.error import DependencyNotInstalled

__all__ = ["ChainRenderer", "RenderedChain", "import_pygame"]


def import_pygame():
    """Import pygame, or raise a DependencyNotInstalled that says how to get it."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame
    except ImportError as e:  # pragma: no cover - depends on the install
        raise DependencyNotInstalled(
            'pygame is not installed: pip install "pendubot_gym[render]"'
        ) from e
    return pygame


class ChainRenderer:
    """Draws a chain of links through given joint positions, with a ghost target pose.

    Args:
        render_mode: ``"human"`` (a window, at ``fps``) or ``"rgb_array"``.
        extent: half-width of the shown square, in the model's length unit.
        size: window / image size in pixels.
        fps: frames per second of the ``"human"`` window.
        title: window caption.
        center: the world point (x, y) at the centre of the view.
    """

    BACKGROUND = (255, 255, 255)
    LINK = (0, 96, 160)
    TARGET = (200, 200, 200)
    JOINT = (30, 30, 30)
    TEXT = (20, 20, 20)

    def __init__(
        self,
        render_mode: str,
        extent: float,
        size: int = 500,
        fps: float = 50.0,
        title: str = "pendubot_gym",
        center=(0.0, 0.0),
    ) -> None:
        self.pygame = import_pygame()
        self.render_mode = render_mode
        self.extent = float(extent)
        self.size = int(size)
        self.fps = float(fps)
        self.title = title
        self.center = (float(center[0]), float(center[1]))
        self.window = None
        self.clock = None
        self.font = None

    def _to_px(self, p) -> tuple[int, int]:
        s = self.size / (2.0 * self.extent)
        cx, cy = self.center
        return (
            int(round(self.size / 2 + (p[0] - cx) * s)),
            int(round(self.size / 2 - (p[1] - cy) * s)),
        )

    def draw(
        self,
        joints: Sequence,
        target: Sequence | None = None,
        text: Sequence[str] = (),
        extra_points: Sequence = (),
    ) -> np.ndarray | None:
        """Draw one frame.

        Args:
            joints: points (k, 2) from the base joint to the tip.
            target: points (k, 2) of the target pose, drawn as a ghost.
            text: lines written at the top left.
            extra_points: further points (m, 2) drawn as dots (a ball, ...).

        Returns:
            The frame (size, size, 3) uint8 for ``"rgb_array"``, else None.
        """
        pg = self.pygame
        if self.font is None:
            pg.font.init()
            self.font = pg.font.Font(None, max(14, self.size // 22))
        if self.render_mode == "human" and self.window is None:
            pg.display.init()
            pg.display.set_caption(self.title)
            self.window = pg.display.set_mode((self.size, self.size))
            self.clock = pg.time.Clock()
        surf = pg.Surface((self.size, self.size))
        surf.fill(self.BACKGROUND)
        width = max(3, self.size // 60)
        cy = self._to_px((0.0, 0.0))[1]
        pg.draw.line(surf, (160, 160, 160), (0, cy), (self.size, cy), 1)
        if target is not None:
            pts = [self._to_px(p) for p in target]
            pg.draw.lines(surf, self.TARGET, False, pts, width)
        pts = [self._to_px(p) for p in joints]
        pg.draw.lines(surf, self.LINK, False, pts, width)
        for p in pts[:-1]:
            pg.draw.circle(surf, self.JOINT, p, width)
        pg.draw.circle(surf, self.LINK, pts[-1], width)
        for p in extra_points:
            pg.draw.circle(surf, (200, 60, 30), self._to_px(p), max(2, width // 2))
        for i, line in enumerate(text):
            surf.blit(self.font.render(line, True, self.TEXT), (8, 6 + i * (self.size // 20)))
        if self.render_mode == "human":
            self.window.blit(surf, (0, 0))
            pg.event.pump()
            pg.display.flip()
            self.clock.tick(self.fps)
            return None
        return np.transpose(np.array(pg.surfarray.pixels3d(surf)), axes=(1, 0, 2)).copy()

    def close(self) -> None:
        if self.window is not None:
            self.pygame.display.quit()
            self.window = None


class RenderedChain:
    """``render()`` and ``close()`` of an env drawn as a link chain (a mixin).

    The env sets ``render_mode``, ``render_size``, ``metadata["render_fps"]`` and
    ``_renderer = None``, and gives :meth:`_view` (the :class:`ChainRenderer` kwargs
    of its view, built at the first frame) and :meth:`_frame` (what to draw now).
    """

    def _view(self) -> dict:
        """``extent`` (and optionally ``center``) of the view, in the model's length unit."""
        raise NotImplementedError

    def _frame(self) -> tuple:
        """``(joints, target, text, extra_points)`` for :meth:`ChainRenderer.draw`."""
        raise NotImplementedError

    def render(self):
        """The current frame: an RGB array (H, W, 3) in ``"rgb_array"`` mode, a window
        update in ``"human"`` mode, None (with a warning) without a render mode."""
        env_id = self.spec.id if self.spec is not None else type(self).__name__
        if self.render_mode is None:
            gym.logger.warn(
                f'render() called without a render_mode; use gym.make("{env_id}", '
                'render_mode="rgb_array")'
            )
            return None
        if self._renderer is None:
            self._renderer = ChainRenderer(
                self.render_mode,
                size=self.render_size,
                fps=self.metadata["render_fps"],
                title=env_id,
                **self._view(),
            )
        joints, target, text, extra = self._frame()
        return self._renderer.draw(joints, target, text, extra_points=extra)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
