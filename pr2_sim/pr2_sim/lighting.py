"""Lights and sensor settings that vary between captures: what a real room and camera change.

The course's world has one light (a white sun of diffuse 0.8 from (-0.5, 0.1, -0.9) and a
0.4 grey ambient) and a perfect sensor. A classifier trained only there learns that light's
colours: under a warm or a cold sun, recognition drops. ``Conditions`` describes one
capture's light and sensor:

* the light: the sun's colour (warm to cold along a colour-temperature line, plus a small
  green/magenta tint), its intensity (a factor on the course's 0.8), its direction, and
  the ambient light's level and colour;
* the sensor: white balance (per-channel gains, the residual error of an auto white
  balance), exposure (one gain on every channel), its tone response (a gamma: cameras and
  renderers map light to pixel values by different curves), per-point colour noise, and
  depth noise that grows with the square of the distance, as a structured-light or stereo
  RGB-D sensor's does.

``sample_conditions`` draws them from ``ConditionRanges`` with a given generator, so a
dataset's conditions are reproducible from its seed; ``apply_light`` puts a light into a
MuJoCo model, ``apply_sensor`` the sensor's effects onto a rendered frame's cloud.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import mujoco
import numpy as np

from pr2_perception.cloud import Cloud

from . import world

SUN_NAME = "sun"
COURSE_SUN_DIFFUSE = 0.8
COURSE_SUN_SPECULAR = 0.2
COURSE_AMBIENT = 0.4
# Sun colours at the ends of the temperature line, roughly a 3000 K tungsten-like and a
# 9000 K overcast-sky white relative to a 6500 K white, each scaled so its brightest
# channel is 1: what a warm evening sun or a cold bluish one does to a white object.
WARM = np.array([1.0, 0.76, 0.52])
COLD = np.array([0.72, 0.86, 1.0])
# Depth noise of a Kinect-type sensor: Khoshelham & Elberink (2012), "Accuracy and
# Resolution of Kinect Depth Data for Indoor Mapping Applications", Sensors 12(2),
# 1437-1454, measured the random depth error growing with the square of the distance,
# from a few millimetres near the sensor to about 4 cm at its 5 m maximum range:
# sigma(z) = k z^2 with k = 0.04 / 5^2 = 1.6e-3 per metre.
KINECT_DEPTH_NOISE = 1.6e-3
# The table the sun's shadow map is centred on: a directional light's shadow box is
# placed at the light's position, so a tilted sun must move to keep the table in it.
_SHADOW_TARGET = np.array([0.6, 0.0, 0.61])
_SHADOW_DISTANCE = 2.4


def temperature_colour(temperature: float) -> np.ndarray:
    """The sun's RGB at ``temperature`` in [-1, 1]: -1 warm, 0 white, +1 cold (see WARM, COLD)."""
    t = float(np.clip(temperature, -1.0, 1.0))
    end = WARM if t < 0 else COLD
    return (1.0 - abs(t)) * np.ones(3) + abs(t) * end


@dataclass(frozen=True)
class Conditions:
    """One capture's light and sensor. ``COURSE`` is the course's world with a perfect sensor."""

    temperature: float = 0.0
    """Sun colour on the warm (-1) to cold (+1) line (``temperature_colour``)."""
    tint: float = 0.0
    """Green (+) / magenta (-) shift of the sun's green channel, a fraction."""
    intensity: float = 1.0
    """The sun's diffuse and specular light as a factor of the course's."""
    direction: tuple = tuple(np.asarray(world.SUN_DIRECTION) / np.linalg.norm(world.SUN_DIRECTION))
    """Unit vector the sun shines along (z < 0: from above)."""
    ambient: float = COURSE_AMBIENT
    """Ambient light level (grey value)."""
    ambient_temperature: float = 0.0
    """Ambient colour on the same warm-cold line."""
    white_balance: tuple = (1.0, 1.0, 1.0)
    """The camera's per-channel gains."""
    exposure: float = 1.0
    """The camera's gain on every channel."""
    gamma: float = 1.0
    """The camera's tone response: a channel at c of full scale (after the gains) comes out
    at c ** (1 / gamma); above 1 brightens the mid-tones and pales the colours."""
    colour_noise: float = 0.0
    """Standard deviation of per-point colour noise, in 0-255 levels."""
    depth_noise: float = 0.0
    """k of the depth noise sigma(z) = k z^2 (1/m); 0 for none (see KINECT_DEPTH_NOISE)."""

    @property
    def sun_colour(self) -> np.ndarray:
        colour = temperature_colour(self.temperature)
        colour[1] *= 1.0 + self.tint
        return colour

    def to_dict(self) -> dict:
        """Plain JSON values (a dataset records one per capture)."""
        return {k: (list(map(float, v)) if isinstance(v, tuple) else float(v))
                for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, values: dict) -> "Conditions":
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown condition fields {unknown}; known: {sorted(known)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})

    def light(self) -> "Conditions":
        """The light alone, the sensor perfect: what ``apply_light`` uses."""
        return dataclasses.replace(self, white_balance=(1.0, 1.0, 1.0), exposure=1.0,
                                   gamma=1.0, colour_noise=0.0, depth_noise=0.0)


COURSE = Conditions()


@dataclass(frozen=True)
class ConditionRanges:
    """Where ``sample_conditions`` draws from. The defaults span the lights of a lit room:
    the course's sun from 0.4 to 1.6 times as bright, warm to cold, from 40 degrees above
    the horizon to straight above, from any side, with half to one and a half times the
    course's ambient; and a consumer RGB-D camera's residual white-balance error (a few
    per cent per channel), exposure, tone response, colour noise and depth noise (none up
    to about twice the Kinect's)."""

    temperature: tuple = (-1.0, 1.0)
    tint: tuple = (-0.05, 0.05)
    intensity: tuple = (0.4, 1.6)
    elevation_deg: tuple = (40.0, 90.0)
    ambient: tuple = (0.2, 0.6)
    ambient_temperature: tuple = (-0.6, 0.6)
    white_balance_sigma: float = 0.05
    exposure: tuple = (0.75, 1.33)
    gamma: tuple = (0.75, 1.6)
    colour_noise: tuple = (0.0, 8.0)
    depth_noise: tuple = (0.0, 3.0e-3)

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in dataclasses.asdict(self).items()}


def sample_light(rng: np.random.Generator, ranges: ConditionRanges = ConditionRanges()) -> Conditions:
    """A random light (the sensor perfect) from ``ranges``."""
    elevation = np.radians(rng.uniform(*ranges.elevation_deg))
    azimuth = rng.uniform(-np.pi, np.pi)
    direction = (np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
                 -np.sin(elevation))
    return Conditions(
        temperature=float(rng.uniform(*ranges.temperature)),
        tint=float(rng.uniform(*ranges.tint)),
        intensity=float(rng.uniform(*ranges.intensity)),
        direction=tuple(float(v) for v in direction),
        ambient=float(rng.uniform(*ranges.ambient)),
        ambient_temperature=float(rng.uniform(*ranges.ambient_temperature)))


def sample_sensor(light: Conditions, rng: np.random.Generator,
                  ranges: ConditionRanges = ConditionRanges()) -> Conditions:
    """``light`` with random sensor settings from ``ranges``. Exposure and gamma are drawn
    uniformly in their logarithms: both are ratios."""
    gains = np.exp(rng.normal(0.0, ranges.white_balance_sigma, 3))
    gains /= gains[1]  # white balance is relative to green, as a camera's gains are
    low, high = np.log(ranges.exposure)
    return dataclasses.replace(
        light, white_balance=tuple(float(g) for g in gains),
        exposure=float(np.exp(rng.uniform(low, high))),
        colour_noise=float(rng.uniform(*ranges.colour_noise)),
        depth_noise=float(rng.uniform(*ranges.depth_noise)),
        gamma=float(np.exp(rng.uniform(*np.log(ranges.gamma)))))


def apply_light(model: mujoco.MjModel, data: mujoco.MjData, conditions: Conditions) -> None:
    """Set the sun and the ambient (headlight) of a world built by ``pr2_sim.world`` to
    ``conditions``' light, and update the light's world pose in ``data``."""
    sun = model.light(SUN_NAME).id
    colour = conditions.sun_colour * conditions.intensity
    direction = np.asarray(conditions.direction, float)
    direction /= np.linalg.norm(direction)
    model.light_diffuse[sun] = COURSE_SUN_DIFFUSE * colour
    model.light_specular[sun] = COURSE_SUN_SPECULAR * colour
    model.light_dir[sun] = direction
    model.light_pos[sun] = _SHADOW_TARGET - _SHADOW_DISTANCE * direction
    model.vis.headlight.ambient[:] = (conditions.ambient
                                      * temperature_colour(conditions.ambient_temperature))
    mujoco.mj_forward(model, data)


def apply_sensor(cloud: Cloud, n_camera_points: int, camera_position,
                 conditions: Conditions, rng: np.random.Generator) -> Cloud:
    """``cloud`` as the sensor of ``conditions`` would give it: its first ``n_camera_points``
    (the camera's; the rest, the haze, are left alone) with white balance, exposure, the
    tone response and colour noise applied to their colours, in that order, and depth
    noise along their rays from ``camera_position``. A new cloud; weights are kept."""
    n = int(n_camera_points)
    xyz = cloud.xyz.copy()
    rgb = cloud.rgb.copy()
    gains = np.asarray(conditions.white_balance, np.float32) * np.float32(conditions.exposure)
    colour = cloud.rgb[:n].astype(np.float32) * gains
    if conditions.gamma != 1.0:
        scaled = np.clip(colour / np.float32(255.0), 0.0, 1.0)
        colour = np.float32(255.0) * scaled ** np.float32(1.0 / conditions.gamma)
    if conditions.colour_noise > 0:
        colour += rng.normal(0.0, conditions.colour_noise, colour.shape).astype(np.float32)
    rgb[:n] = np.clip(np.rint(colour), 0, 255).astype(np.uint8)
    if conditions.depth_noise > 0 and n:
        rays = cloud.xyz[:n].astype(np.float64) - np.asarray(camera_position, np.float64)
        distance = np.linalg.norm(rays, axis=1)
        error = rng.normal(0.0, 1.0, n) * conditions.depth_noise * distance ** 2
        # Moved along its own ray: the sensor errs in range, not sideways.
        xyz[:n] = (cloud.xyz[:n] + rays * (error / np.maximum(distance, 1e-9))[:, None]) \
            .astype(np.float32)
    return Cloud(xyz, rgb, cloud.weight)
