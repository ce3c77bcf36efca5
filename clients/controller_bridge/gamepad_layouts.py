"""Where each named gamepad control sits among a joystick's raw axes, buttons and hats, per pad.

pygame numbers a joystick's inputs in the order the pad's driver reports them, and that order
differs between pads: on Linux an Xbox pad's button 6 is Back, a PlayStation pad's is L2 (its
Back, "Share", is button 8), and a Switch Pro pad has digital triggers (buttons 7 and 8) and its
right stick on axes 2 and 3. A `GamepadLayout` says, for each control the bridge uses, where to
read it, in the terms of SDL's GameController mapping strings (SDL is what pygame runs on):
``b6`` a button, ``a2`` an axis, ``+a2``/``-a2`` half of one, ``a1~`` an inverted one, ``h0.4``
hat 0's bit 4 (1 up, 2 right, 4 down, 8 left).

`pick_layout` chooses, in this order:

1. SDL's own mapping for the pad, when SDL's mapping database knows it (pygame's
   ``pygame._sdl2.controller.Controller(i).get_mapping()``; SDL 2.28.4 in pygame 2.6.1 has 343
   Linux entries, among them Xbox, PS3/PS4/PS5 and Switch Pro pads);
2. else a built-in layout for the pad's family, recognised by the USB vendor in its SDL GUID
   (Microsoft, Sony, Nintendo) or else by its name: `XBOX`, `PLAYSTATION` and `SWITCH_PRO`,
   each the order of the Linux kernel driver for that family (xpad, hid-playstation/hid-sony,
   hid-nintendo);
3. else `XBOX` (most third-party pads offer an XInput mode).

A calibration's ``offsets["axes"]`` and ``offsets["buttons"]`` then override single controls
(`GamepadLayout.with_overrides`): ``{"axes": {"right_trigger": 5}, "buttons": {"a": "b1"}}``,
an index or an SDL source string per control name. Button names follow SDL's *labels* (on a
Nintendo pad, ``a`` is the button printed A, as SDL does by default).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

from clients.controller_bridge.errors import CalibrationError

AXIS_NAMES = ("left_x", "left_y", "right_x", "right_y", "left_trigger", "right_trigger")
BUTTON_NAMES = ("a", "b", "x", "y", "lb", "rb", "back", "start", "guide", "left_stick",
                "right_stick", "dpad_up", "dpad_down", "dpad_left", "dpad_right")
SDL_NAMES = {
    "leftx": "left_x", "lefty": "left_y", "rightx": "right_x", "righty": "right_y",
    "lefttrigger": "left_trigger", "righttrigger": "right_trigger", "a": "a", "b": "b",
    "x": "x", "y": "y", "leftshoulder": "lb", "rightshoulder": "rb", "back": "back",
    "start": "start", "guide": "guide", "leftstick": "left_stick", "rightstick": "right_stick",
    "dpup": "dpad_up", "dpdown": "dpad_down", "dpleft": "dpad_left", "dpright": "dpad_right",
}
"""SDL's control names -> the bridge's (`GamepadState`); SDL's others (misc1, paddles, touchpad)
are not used."""
HAT_BITS = {"up": 1, "right": 2, "down": 4, "left": 8}
_SOURCE = re.compile(r"(?P<half>[+-]?)(?:a(?P<axis>\d+)|b(?P<button>\d+)|h(?P<hat>\d+)\."
                     r"(?P<mask>\d+))(?P<inverted>~?)")

Half = Literal["", "+", "-"]


@dataclass(frozen=True)
class Source:
    """Where one control is read: an axis (whole, or its ``+``/``-`` half), a button, or a bit
    of a hat."""

    kind: Literal["axis", "button", "hat"]
    index: int
    mask: int = 0
    half: Half = ""
    inverted: bool = False

    @classmethod
    def parse(cls, text: str) -> Source:
        """An SDL mapping source (``a2``, ``+a2``, ``a1~``, ``b7``, ``h0.4``)."""
        match = _SOURCE.fullmatch(text.strip())
        if match is None:
            raise ValueError(f"not an SDL input (a<N>, +a<N>, -a<N>, a<N>~, b<N>, h<N>.<bit>): "
                             f"{text!r}")
        half: Half = match["half"]  # type: ignore[assignment]
        if match["axis"] is not None:
            return cls("axis", int(match["axis"]), half=half, inverted=bool(match["inverted"]))
        if half or match["inverted"]:
            raise ValueError(f"only an axis has halves or inversion: {text!r}")
        if match["button"] is not None:
            return cls("button", int(match["button"]))
        return cls("hat", int(match["hat"]), mask=int(match["mask"]))

    def text(self) -> str:
        if self.kind == "axis":
            return f"{self.half}a{self.index}{'~' if self.inverted else ''}"
        return f"b{self.index}" if self.kind == "button" else f"h{self.index}.{self.mask}"

    def value(self, axes: Sequence[float], buttons: Sequence[bool],
              hats: Sequence[tuple[int, int]]) -> float | None:
        """This input's reading (axes -1..1, halves 0..1, buttons and hat bits 0 or 1), or
        None when the pad has no such input."""
        if self.kind == "button":
            return float(bool(buttons[self.index])) if self.index < len(buttons) else None
        if self.kind == "hat":
            return float(bool(hat_mask(hats[self.index]) & self.mask)) \
                if self.index < len(hats) else None
        if self.index >= len(axes):
            return None
        value = -float(axes[self.index]) if self.inverted else float(axes[self.index])
        if self.half == "+":
            return max(0.0, value)
        if self.half == "-":
            return max(0.0, -value)
        return value


def hat_mask(hat: tuple[int, int]) -> int:
    """pygame's hat reading ``(x, y)`` (y = +1 up) as SDL's bit mask."""
    x, y = hat
    return ((HAT_BITS["up"] if y > 0 else 0) | (HAT_BITS["down"] if y < 0 else 0)
            | (HAT_BITS["right"] if x > 0 else 0) | (HAT_BITS["left"] if x < 0 else 0))


@dataclass(frozen=True)
class GamepadLayout:
    """The sources of the bridge's named controls for one kind of pad; `origin` says where the
    layout came from (shown by ``tandem-controller-bridge inspect``)."""

    name: str
    origin: str
    controls: Mapping[str, Source] = field(default_factory=dict)

    def read(self, axes: Sequence[float], buttons: Sequence[bool],
             hats: Sequence[tuple[int, int]]) -> tuple[dict[str, float], frozenset[str]]:
        """Raw readings -> (named axes, names of the buttons held). Sticks read -1..1 (+y pulled
        towards the operator, as SDL reports them); triggers 0 released .. 1 pressed, whatever
        their source (a whole axis rests at -1, as SDL's triggers do; a half axis or a digital
        trigger rests at 0)."""
        named: dict[str, float] = {}
        held: set[str] = set()
        for name, source in self.controls.items():
            value = source.value(axes, buttons, hats)
            if value is None:
                continue
            if name in AXIS_NAMES:
                if name.endswith("_trigger") and source.kind == "axis" and not source.half:
                    value = (value + 1.0) / 2.0
                named[name] = value
            elif value > 0.5:
                held.add(name)
        return named, frozenset(held)

    def with_overrides(self, offsets: Mapping[str, Any]) -> GamepadLayout:
        """This layout with a calibration's ``offsets["axes"]`` / ``offsets["buttons"]``
        applied; an unknown control or a bad source is a `CalibrationError` naming it."""
        changes: dict[str, Source] = {}
        for group, names, default_kind in (("axes", AXIS_NAMES, "a"),
                                           ("buttons", BUTTON_NAMES, "b")):
            entries = offsets.get(group) or {}
            if not isinstance(entries, Mapping):
                raise CalibrationError(f"offsets[{group!r}] must map control names to inputs, "
                                       f"got {entries!r}")
            for name, spec in entries.items():
                if name not in names:
                    raise CalibrationError(f"offsets[{group!r}]: unknown control {name!r} "
                                           f"(known: {', '.join(names)})")
                changes[name] = _override_source(group, name, spec, default_kind)
        if not changes:
            return self
        return GamepadLayout(name=self.name, origin=f"{self.origin} + calibration overrides",
                             controls={**self.controls, **changes})


def _override_source(group: str, name: str, spec: Any, default_kind: str) -> Source:
    text = f"{default_kind}{spec}" if isinstance(spec, int) and not isinstance(spec, bool) \
        else spec
    if not isinstance(text, str) or (isinstance(spec, int) and spec < 0):
        raise CalibrationError(f"offsets[{group!r}][{name!r}] must be an index >= 0 or an SDL "
                               f"input string, got {spec!r}")
    try:
        return Source.parse(text)
    except ValueError as exc:
        raise CalibrationError(f"offsets[{group!r}][{name!r}]: {exc}") from None


def overrides_from_pairs(pairs: Sequence[str]) -> dict[str, dict[str, str]]:
    """``["right_trigger=a4", "a=b1"]`` (the command line's ``--map``) as calibration offsets
    ``{"axes": {"right_trigger": "a4"}, "buttons": {"a": "b1"}}``; a bad pair is a
    `CalibrationError` that names it."""
    overrides: dict[str, dict[str, str]] = {"axes": {}, "buttons": {}}
    for pair in pairs:
        control, sep, source = (part.strip() for part in pair.partition("="))
        if not sep or not control or not source:
            raise CalibrationError(f"--map takes CONTROL=INPUT (e.g. right_trigger=a4), got "
                                   f"{pair!r}")
        group = "axes" if control in AXIS_NAMES else "buttons" if control in BUTTON_NAMES \
            else None
        if group is None:
            raise CalibrationError(f"--map {pair!r}: unknown control {control!r} (known: "
                                   f"{', '.join(AXIS_NAMES + BUTTON_NAMES)})")
        try:
            overrides[group][control] = Source.parse(source).text()
        except ValueError as exc:
            raise CalibrationError(f"--map {pair!r}: {exc}") from None
    return {group: entries for group, entries in overrides.items() if entries}


def merged_offsets(offsets: Mapping[str, Any], overrides: Mapping[str, Mapping[str, str]]
                   ) -> dict[str, Any]:
    """`offsets` with `overrides` added control by control (a newer entry wins)."""
    merged = dict(offsets)
    for group, entries in overrides.items():
        merged[group] = {**dict(offsets.get(group) or {}), **entries}
    return merged


def layout_from_sdl(mapping: Mapping[str, str], name: str) -> GamepadLayout:
    """A layout from SDL's mapping of a pad, as pygame's ``Controller.get_mapping()`` returns
    it (``{"a": "b0", "leftx": "a0", ...}``; keys SDL uses for other things are skipped)."""
    controls: dict[str, Source] = {}
    for key, value in mapping.items():
        ours = SDL_NAMES.get(key)
        if ours is None:
            continue
        try:
            controls[ours] = Source.parse(value)
        except ValueError:
            continue  # a source form this bridge does not read; the control stays unmapped
    return GamepadLayout(name=f"sdl:{name}", origin="SDL mapping database", controls=controls)


def parse_sdl_mapping_line(line: str) -> tuple[str, str, dict[str, str]]:
    """(GUID, name, mapping) of one line of SDL's mapping database format."""
    guid, name, *fields = [part for part in line.strip().split(",") if part]
    mapping = dict(part.split(":", 1) for part in fields if ":" in part)
    return guid, name, mapping


def _layout(name: str, origin: str, spec: Mapping[str, str]) -> GamepadLayout:
    return GamepadLayout(name=name, origin=origin,
                         controls={control: Source.parse(text) for control, text in spec.items()})


_DPAD = {"dpad_up": "h0.1", "dpad_right": "h0.2", "dpad_down": "h0.4", "dpad_left": "h0.8"}
XBOX = _layout("xbox", "built-in (Xbox / XInput order)", {
    "left_x": "a0", "left_y": "a1", "left_trigger": "a2", "right_x": "a3", "right_y": "a4",
    "right_trigger": "a5", "a": "b0", "b": "b1", "x": "b2", "y": "b3", "lb": "b4", "rb": "b5",
    "back": "b6", "start": "b7", "guide": "b8", "left_stick": "b9", "right_stick": "b10",
    **_DPAD})
PLAYSTATION = _layout("playstation", "built-in (PlayStation, Linux hid-playstation order)", {
    "left_x": "a0", "left_y": "a1", "left_trigger": "a2", "right_x": "a3", "right_y": "a4",
    "right_trigger": "a5", "a": "b0", "b": "b1", "y": "b2", "x": "b3", "lb": "b4", "rb": "b5",
    "back": "b8", "start": "b9", "guide": "b10", "left_stick": "b11", "right_stick": "b12",
    **_DPAD})
"""Cross = a, circle = b, triangle = y, square = x; L2/R2 are also buttons 6/7 (not used)."""
SWITCH_PRO = _layout("switch_pro", "built-in (Switch Pro, Linux hid-nintendo order)", {
    "left_x": "a0", "left_y": "a1", "right_x": "a2", "right_y": "a3", "left_trigger": "b7",
    "right_trigger": "b8", "b": "b0", "a": "b1", "x": "b2", "y": "b3", "lb": "b5", "rb": "b6",
    "back": "b9", "start": "b10", "guide": "b11", "left_stick": "b12", "right_stick": "b13",
    **_DPAD})
"""ZL/ZR are digital: the hand closes fully or not at all."""
FAMILIES = {"xbox": XBOX, "playstation": PLAYSTATION, "switch_pro": SWITCH_PRO}
VENDOR_FAMILIES = {0x045E: "xbox", 0x054C: "playstation", 0x057E: "switch_pro"}
"""USB vendor ids: Microsoft, Sony, Nintendo."""
NAME_HINTS = (
    ("xbox", ("xbox", "x-box", "xinput", "x360")),
    ("switch_pro", ("pro controller", "switch", "nintendo")),
    ("playstation", ("playstation", "dualshock", "dualsense", "ps3", "ps4", "ps5", "sony",
                     "wireless controller")),
)
"""In this order: "Xbox Wireless Controller" is an Xbox pad, a bare "Wireless Controller" is
how a DualShock 4 names itself."""


def guid_usb_ids(guid: str) -> tuple[int, int] | None:
    """(vendor, product) from an SDL joystick GUID string, or None when the GUID does not carry
    USB ids (SDL then stores part of the name in it). SDL's layout: little-endian 16-bit bus,
    CRC, vendor, 0, product, 0, version, driver."""
    try:
        raw = bytes.fromhex(guid)
    except ValueError:
        return None
    if len(raw) != 16 or raw[6:8] != b"\0\0" or raw[10:12] != b"\0\0":
        return None
    vendor = int.from_bytes(raw[4:6], "little")
    product = int.from_bytes(raw[8:10], "little")
    return (vendor, product) if vendor else None


def pad_family(name: str, guid: str = "") -> str | None:
    """``xbox``, ``playstation`` or ``switch_pro`` from the USB vendor or else the name."""
    ids = guid_usb_ids(guid)
    if ids is not None and ids[0] in VENDOR_FAMILIES:
        return VENDOR_FAMILIES[ids[0]]
    lowered = name.lower()
    for family, hints in NAME_HINTS:
        if any(hint in lowered for hint in hints):
            return family
    return None


def pick_layout(name: str, guid: str = "", sdl_mapping: Mapping[str, str] | None = None
                ) -> GamepadLayout:
    """The layout for a pad (see the module docstring for the order)."""
    if sdl_mapping:
        layout = layout_from_sdl(sdl_mapping, name)
        if layout.controls:
            return layout
    family = pad_family(name, guid)
    if family is None:
        return GamepadLayout(XBOX.name, f"{XBOX.origin}, as no family was recognised",
                             XBOX.controls)
    layout = FAMILIES[family]
    ids = guid_usb_ids(guid)
    how = f"USB vendor {ids[0]:04x}" if ids and ids[0] in VENDOR_FAMILIES else f"name {name!r}"
    return GamepadLayout(layout.name, f"{layout.origin}, recognised by {how}", layout.controls)
