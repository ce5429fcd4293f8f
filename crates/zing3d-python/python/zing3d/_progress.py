"""Progress bars: tqdm when it is installed, else one line on stderr that is rewritten."""

from __future__ import annotations

import sys
from typing import Any, Optional


class Bar:
    """A progress bar over ``total`` steps named ``unit``."""

    def __init__(self, description: str, unit: str) -> None:
        self._description = description
        self._unit = unit
        self._bar: Any = None
        self._total: Optional[int] = None
        self._position = 0
        self._postfix = ""

    def start(self, total: int, done: int = 0) -> None:
        self._total = total
        self._position = done
        try:
            from tqdm.auto import tqdm
        except ImportError:
            self._draw()
            return
        self._bar = tqdm(total=total, initial=done, desc=self._description, unit=self._unit, leave=False)

    def update(self, position: int, postfix: str = "") -> None:
        self._position = position
        self._postfix = postfix
        if self._bar is not None:
            self._bar.n = position
            if postfix:
                self._bar.set_postfix_str(postfix, refresh=False)
            self._bar.refresh()
        else:
            self._draw()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
        elif self._total is not None:
            sys.stderr.write("\r\x1b[K")
            sys.stderr.flush()

    def _draw(self) -> None:
        total = self._total or 0
        width = 30
        filled = width * self._position // total if total else 0
        line = f"{self._description} [{'=' * filled}{' ' * (width - filled)}] {self._position}/{total} {self._unit}"
        if self._postfix:
            line += f" {self._postfix}"
        sys.stderr.write("\r" + line)
        sys.stderr.flush()
