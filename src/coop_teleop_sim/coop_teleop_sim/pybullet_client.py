"""What every plant that owns a PyBullet physics client shares: closing it, once."""

from __future__ import annotations

import pybullet as p


class OwnsPhysicsClient:
    """Mixin for a class keeping its PyBullet client id in ``self._cid`` (-1 when closed)."""

    _cid = -1

    def close(self) -> None:
        """Disconnect this plant's physics client (idempotent)."""
        if self._cid >= 0:
            try:
                p.disconnect(physicsClientId=self._cid)
            except p.error:  # already disconnected
                pass
            self._cid = -1

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:  # interpreter shutdown
            pass
