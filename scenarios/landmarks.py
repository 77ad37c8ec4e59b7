"""The schema tables of the field and its landmarks: ``[field]``, ``[[field.poles]]`` (poles
with optional colour bands and mirror twins, the AIBO's) and ``[field.landmarks]`` (any number
of point landmarks given as arrays). ``Field.all_landmarks`` is every landmark in the
simulator's order."""

from __future__ import annotations

import dataclasses
import functools

from scenarios.kinds import (
    Array,
    Context,
    Flag,
    Integer,
    OptionalTable,
    OptionalValue,
    Real,
    Tables,
    Text,
    join,
    option,
)

#: Colour bands a pole can carry, in the order of the Gutmann log's colour codes 0..3.
COLORS = ("green", "magenta", "yellow", "blue")

_POSITIVE = Real(0.0, low_open=True)
_XY = Array(Real(), length=2)

_frozen = dataclasses.dataclass(frozen=True, kw_only=True)


@_frozen
class Pole:
    """A landmark pole: a point landmark with a radius, optionally two colour bands and a
    mirror twin."""

    id: int = option(Integer(0), doc="signature the vision system reports for this pole")
    position: tuple[float, float] = option(_XY, doc="(x, y) of the pole's centre [m]")
    colors: tuple[str, str] | None = option(
        OptionalValue(Array(Text(COLORS), length=2)),
        None,
        doc="(top, bottom) colour bands; left out: an uncoloured landmark",
    )
    radius: float = option(_POSITIVE, 0.05, doc="pole radius [m]")
    twin: int = option(
        Integer(-1), -1, doc="id of the mirror-twin pole it can be mistaken for, -1 for none"
    )
    solid: bool = option(
        Flag(), True, doc="a body the robot bumps into and that hides what lies behind it"
    )


@_frozen
class LandmarkTable:
    """Point landmarks given as arrays (for maps of many landmarks): uncoloured, without
    twins, all of one radius."""

    ids: tuple[int, ...] = option(
        Array(Integer(0), min_items=1), doc="signatures the vision system reports"
    )
    positions: tuple[tuple[float, float], ...] = option(
        Array(_XY, min_items=1), doc="(x, y) of each landmark, in the order of ids [m]"
    )
    radius: float = option(_POSITIVE, 0.05, doc="radius of every landmark [m]")
    solid: bool = option(
        Flag(),
        True,
        doc="bodies the robot bumps into and that hide what lies behind them; false: marks "
        "that neither collide nor occlude",
    )

    def check(self, key: str, context: Context) -> None:
        if len(self.positions) != len(self.ids):
            raise context.fail(
                join(key, "positions"),
                f"{len(self.ids)} positions, one per id",
                f"{len(self.positions)} positions",
            )


@_frozen
class Field:
    """The field: a rectangle centred on the origin, x along the long side, and its
    landmarks: the poles, then the points of ``[field.landmarks]``."""

    length: float = option(_POSITIVE, doc="extent along x [m]")
    width: float = option(_POSITIVE, doc="extent along y [m]")
    poles: tuple[Pole, ...] = option(Tables(Pole), (), doc="the landmark poles")
    landmarks: LandmarkTable | None = option(
        OptionalTable(LandmarkTable), None, doc="further point landmarks given as arrays"
    )
    marked_points: tuple[tuple[float, float], ...] = option(
        Array(_XY), (), doc="(x, y) points whose visits are the sparse ground truth [m]"
    )
    marker_tolerance: float = option(
        _POSITIVE, 0.05, doc="distance within which a marked point counts as reached [m]"
    )

    @functools.cached_property
    def all_landmarks(self) -> tuple[Pole, ...]:
        """Every landmark as a :class:`Pole`: the poles, then the ``[field.landmarks]``
        points (uncoloured, no twin), the simulator's landmark order."""
        table = self.landmarks
        if table is None:
            return self.poles
        points = tuple(
            Pole(id=landmark, position=position, radius=table.radius, solid=table.solid)
            for landmark, position in zip(table.ids, table.positions, strict=True)
        )
        return self.poles + points

    def _key_of(self, key: str, index: int, item: str) -> str:
        """The dotted key of ``item`` ("id" or "position") of landmark ``index`` of
        :attr:`all_landmarks`."""
        if index < len(self.poles):
            return join(join(join(key, "poles"), index), item)
        return join(join(join(key, "landmarks"), f"{item}s"), index - len(self.poles))

    def check(self, key: str, context: Context) -> None:
        landmarks = self.all_landmarks
        if not landmarks:
            raise context.invalid(
                key, f"expected at least one landmark in {key}.poles or {key}.landmarks"
            )
        by_id: dict[int, Pole] = {}
        for index, pole in enumerate(landmarks):
            if pole.id in by_id:
                raise context.fail(
                    self._key_of(key, index, "id"), "an id no other landmark has", pole.id
                )
            by_id[pole.id] = pole
            x, y = pole.position
            if abs(x) > self.length / 2 or abs(y) > self.width / 2:
                raise context.fail(
                    self._key_of(key, index, "position"),
                    f"a point on or inside the {self.length:g} m x {self.width:g} m field",
                    list(pole.position),
                )
        for index, pole in enumerate(self.poles):
            if pole.twin != -1:
                twin = by_id.get(pole.twin)
                if twin is None or twin is pole or twin.twin != pole.id:
                    raise context.fail(
                        join(join(join(key, "poles"), index), "twin"),
                        f"-1 or the id of another pole whose twin is {pole.id}",
                        pole.twin,
                    )
        for index, (x, y) in enumerate(self.marked_points):
            if abs(x) >= self.length / 2 or abs(y) >= self.width / 2:
                raise context.fail(
                    join(join(key, "marked_points"), index),
                    "a point inside the field",
                    [x, y],
                )
