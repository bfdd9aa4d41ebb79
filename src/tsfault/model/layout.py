"""Named blocks of flat vectors: the layouts of a generated loop's state, record, parameters and
work vectors (:mod:`tsfault.model.codegen` allocates them; the compiled loop and its results
read them). Plain values, cheap to import."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Block", "Layout"]


@dataclass(frozen=True)
class Block:
    """A named block ``[offset, offset + size)`` of a flat vector, viewed with ``shape``."""

    name: str
    offset: int
    shape: tuple[int, ...]

    @property
    def size(self) -> int:
        return int(np.prod(self.shape, dtype=np.int64))

    @property
    def stop(self) -> int:
        return self.offset + self.size


@dataclass
class Layout:
    """Named blocks of one flat vector, allocated in order (the only place offsets live)."""

    vector: str
    blocks: dict[str, Block] = field(default_factory=dict)
    size: int = 0

    def add(self, name: str, shape: tuple[int, ...] | int) -> Block:
        if name in self.blocks:
            raise ValueError(f"{self.vector} block {name!r} allocated twice")
        shape = (shape,) if isinstance(shape, int) else tuple(int(s) for s in shape)
        block = Block(name, self.size, shape)
        self.blocks[name] = block
        self.size = block.stop
        return block

    def __getitem__(self, name: str) -> Block:
        return self.blocks[name]

    def __contains__(self, name: str) -> bool:
        return name in self.blocks

    def fill(self, values: dict[str, np.ndarray], dtype=float) -> np.ndarray:
        """The flat vector with every block set from ``values`` (by name)."""
        out = np.zeros(max(self.size, 1), dtype=dtype)
        for name, block in self.blocks.items():
            arr = np.asarray(values[name], dtype=dtype)
            if arr.shape != block.shape:
                raise ValueError(
                    f"{self.vector} block {name!r} has shape {arr.shape}; expected {block.shape}"
                )
            out[block.offset : block.stop] = arr.reshape(-1)
        return out
