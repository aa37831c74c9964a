"""A loaded venue: the validated spec plus its passes as tensors.

Passes are read once (float16 storage, float32 maths) and copied to each
device on first use; so are the fixture positions' distance maps
(``lights[].shadow``), which shadow the fog inside beams.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from showrender.errors import FormatError
from showrender.formats.display_image import read_image
from showrender.formats.exr import read_exr
from showrender.formats.venue_json import read_venue_json
from showrender.kernel.camera import camera_rays
from showrender.kernel.relight import SceneTensors, make_scene, to_tiles, with_fog_samples
from showrender.kernel.shadow import NOTHING_HIT
from showrender.model.venue import VenueSpec

GOBO_MAX_SIZE = 1024


@dataclass
class Venue:
    """A venue ready to render.

    positions: (H, W, 3) float32 world XYZ (0 where the ray escaped).
    hit: (H, W) bool.
    passes: (L, H, W, 3) float16 linear radiance, in ``spec.lights`` order.
    shadows: per light, its lat-long distance map (Hs, 2 Hs) float16 metres
        (+inf: nothing hit), or None where the light has none; the same order.
    """

    spec: VenueSpec
    positions: torch.Tensor
    hit: torch.Tensor
    passes: torch.Tensor
    shadows: list[torch.Tensor | None] = field(default_factory=list)
    gobo_images: dict[str, torch.Tensor] = field(default_factory=dict)
    # name prefix -> loader(name) for gobos made on demand (projector movie frames)
    gobo_sources: dict = field(default_factory=dict, repr=False)
    _device_cache: dict = field(default_factory=dict, repr=False)

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def height(self) -> int:
        return self.spec.camera.height

    @property
    def width(self) -> int:
        return self.spec.camera.width

    @property
    def light_ids(self) -> list[str]:
        return [light.id for light in self.spec.lights]

    @property
    def fog_far(self) -> float:
        """Where escaped camera rays stop for fog: the venue's ``fog_far_m``,
        else twice the farthest surface the camera sees (at least 10 m)."""
        if self.spec.fog_far_m is not None:
            return self.spec.fog_far_m
        cam = torch.tensor(self.spec.camera.position, dtype=torch.float32)
        if not bool(self.hit.any()):
            return 50.0
        far = (self.positions[self.hit] - cam).norm(dim=-1).max().item()
        return max(10.0, 2.0 * far)

    def gobo(self, name: str) -> torch.Tensor:
        """(S, S, C) float32 image of a venue gobo or an image path, loaded once;
        C is 1 for a grey gobo, 3 for a coloured (glass) one."""
        if name not in self.gobo_images:
            for prefix, load in self.gobo_sources.items():
                if name.startswith(prefix):
                    return load(name)
            if name in self.spec.gobos:
                path = self.spec.gobos[name]
            elif Path(name).is_file():
                path = Path(name)
            else:
                known = ", ".join(sorted(self.spec.gobos)) or "none"
                raise FormatError(None, "gobo", f"unknown gobo {name!r}: not a venue gobo (venue has: {known}) nor an image file")
            self.gobo_images[name] = _load_gobo(path)
        return self.gobo_images[name]

    def scene(self, device: torch.device, steps: int, seed: int, light_index: list[int] | None = None,
              fog_step: int = 1) -> SceneTensors:
        """The kernel's view of the venue on ``device``, for the lights in ``light_index``
        (default all), with a fog jitter table of ``steps`` steps fixed by ``seed``, and
        the fog marched on every ``fog_step``-th pixel (``render.fog_scale`` = 1 / fog_step)."""
        base = self._on_device(device)
        jitter = base.jitter
        if steps > 0:
            key = ("jitter", device, steps, seed)
            if key not in self._device_cache:
                gen = torch.Generator().manual_seed(seed)
                table = torch.rand((self.height, self.width, steps), generator=gen)
                self._device_cache[key] = to_tiles(table, self.height, self.width).to(device)
            jitter = self._device_cache[key]
        index = torch.arange(len(self.spec.lights)) if light_index is None else torch.tensor(light_index, dtype=torch.long)
        index = index.to(device)
        scene = replace(base, jitter=jitter, light_index=index,
                        light_pos=base.light_pos[index], pass_intensity=base.pass_intensity[index],
                        shadow_offset=base.shadow_offset[index], shadow_rows=base.shadow_rows[index])
        if steps > 0 and fog_step > 1:
            # The samples and their upsampling weights depend on the pixels alone: made once.
            key = ("fog samples", device, steps, seed, fog_step)
            if key not in self._device_cache:
                self._device_cache[key] = with_fog_samples(replace(base, jitter=jitter), fog_step)
            samples = self._device_cache[key]
            scene = replace(scene, coarse=samples.coarse, guide=samples.guide)
        return scene

    def gobo_stack(self, names: list[str], device: torch.device) -> torch.Tensor:
        """(G, S, S, 3) on ``device``: index 0 open white, then ``names`` in order."""
        images = [self.gobo(n) for n in names]
        size = max([64] + [im.shape[0] for im in images])
        # Metal gobos are grey: one channel is a third of the lookups.
        channels = max(im.shape[2] for im in images) if images else 1
        stack = [torch.ones((size, size, channels))]
        stack += [_resize_square(im, size).expand(size, size, channels) for im in images]
        return torch.stack(stack).to(device)

    def _on_device(self, device: torch.device) -> SceneTensors:
        if device not in self._device_cache:
            cam = self.spec.camera
            cam_pos = torch.tensor(cam.position, dtype=torch.float32)
            rays = camera_rays(
                cam_pos.double(), torch.tensor(cam.look_at).double(), torch.tensor(cam.up).double(),
                cam.fov_deg, cam.width, cam.height, cam.fov_axis,
            ).float()
            to_surface = self.positions - cam_pos
            dist = to_surface.norm(dim=-1)
            view = torch.where(self.hit[..., None], to_surface / dist.clamp_min(1e-9)[..., None], rays)
            t_max = torch.where(self.hit, dist, torch.full_like(dist, self.fog_far))
            self._device_cache[device] = make_scene(
                self.positions.to(device), self.hit.to(device), self.passes.to(device),
                torch.tensor([light.position for light in self.spec.lights], dtype=torch.float32, device=device),
                torch.tensor([light.pass_intensity for light in self.spec.lights], dtype=torch.float32, device=device),
                cam_pos.to(device), view.to(device), t_max.to(device),
                shadow_maps=self.shadows or None,
            )
        return self._device_cache[device]


def load_venue(path: str | Path) -> Venue:
    """Read ``venue.json`` and every pass it names, validating sizes and content.

    Args:
        path: the venue folder or its venue.json.
    """
    spec = read_venue_json(path)
    cam = spec.camera
    venue_file = spec.path / "venue.json"
    pos, names = read_exr(spec.position_pass)
    _check_size(venue_file, "position_pass", spec.position_pass, pos, cam.width, cam.height)
    if pos.shape[2] < 4:
        raise FormatError(venue_file, "position_pass",
                          f"{spec.position_pass.name} has channels {','.join(names)}; expected RGBA (A = hit mask)")
    hit = pos[:, :, 3] > 0.5
    xyz = pos[:, :, :3]
    bad = hit & ~np.isfinite(xyz).all(axis=2)
    if bad.any():
        y, x = np.argwhere(bad)[0]
        raise FormatError(venue_file, "position_pass",
                          f"{spec.position_pass.name} has {int(bad.sum())} hit pixels with NaN or infinite positions "
                          f"(first at x={x}, y={y})")
    xyz = np.where(hit[:, :, None], xyz, 0.0).astype(np.float32)
    passes = np.empty((len(spec.lights), cam.height, cam.width, 3), dtype=np.float16)
    for i, light in enumerate(spec.lights):
        field_name = f"lights[{i}].pass"
        if not light.pass_path.is_file():
            raise FormatError(venue_file, field_name, f"missing pass file {light.pass_path.name} for light {light.id!r}")
        img, _ = read_exr(light.pass_path)
        _check_size(venue_file, field_name, light.pass_path, img, cam.width, cam.height)
        rgb = img[:, :, :3] if img.shape[2] >= 3 else np.repeat(img[:, :, :1], 3, axis=2)
        if not np.isfinite(rgb).all():
            raise FormatError(venue_file, field_name, f"{light.pass_path.name} contains NaN or infinite pixels")
        if (rgb < 0).any():
            raise FormatError(venue_file, field_name, f"{light.pass_path.name} has negative radiance")
        passes[i] = rgb
    shadows = [None if light.shadow_path is None else
               load_shadow_map(venue_file, f"lights[{i}].shadow", light.shadow_path)
               for i, light in enumerate(spec.lights)]
    return Venue(
        spec=spec,
        positions=torch.from_numpy(xyz),
        hit=torch.from_numpy(hit),
        passes=torch.from_numpy(passes),
        shadows=shadows,
    )


def load_shadow_map(venue_file: Path, field_name: str, path: Path) -> torch.Tensor:
    """A light's lat-long distance map (FORMATS.md ``lights[].shadow``), validated: (H, 2H) float16 metres.

    float16 halves the memory (a 2048x1024 map is 4 MB, not 8) and its 0.05 % step is far
    below the lookup's 1 % bias; distances beyond its 65504 m, like the spec's 1e30
    "nothing hit", become +inf.
    """
    if not path.is_file():
        raise FormatError(venue_file, field_name, f"missing distance map file {path.name}")
    try:
        img, names = read_exr(path)
    except FormatError as err:
        raise FormatError(venue_file, field_name, f"{path.name}: {err.detail}") from None
    if img.shape[2] != 1 or names != ["Z"]:
        raise FormatError(venue_file, field_name,
                          f"{path.name} has channels {','.join(names)}; "
                          "expected one channel named Z (distance in metres)")
    height, width = img.shape[:2]
    if width != 2 * height:
        raise FormatError(venue_file, field_name,
                          f"{path.name} is {width}x{height}; expected width = 2 x height (lat-long layout)")
    depth = img[:, :, 0]
    bad = np.isnan(depth)
    if bad.any():
        y, x = np.argwhere(bad)[0]
        raise FormatError(venue_file, field_name,
                          f"{path.name} has {int(bad.sum())} NaN distances (first at x={x}, y={y})")
    bad = depth < 0
    if bad.any():
        y, x = np.argwhere(bad)[0]
        raise FormatError(venue_file, field_name, f"{path.name} has {int(bad.sum())} negative distances "
                          f"(first {float(depth[y, x]):g} m at x={x}, y={y}); expected metres >= 0")
    depth = np.where(depth >= NOTHING_HIT, np.inf, depth)
    with np.errstate(over="ignore"):
        return torch.from_numpy(depth.astype(np.float16))


def _check_size(venue_file: Path, field_name: str, path: Path, img: np.ndarray, width: int, height: int) -> None:
    if img.shape[1] != width or img.shape[0] != height:
        raise FormatError(venue_file, field_name,
                          f"{path.name} is {img.shape[1]}x{img.shape[0]}, expected {width}x{height} "
                          "(the camera's resolution; all passes must match)")


def _load_gobo(path: Path) -> torch.Tensor:
    img = read_image(path)
    channels = img.shape[2]
    rgb = img[:, :, :3] if channels >= 3 else img[:, :, :1]
    if rgb.shape[2] == 3 and np.array_equal(rgb[:, :, 0], rgb[:, :, 1]) and np.array_equal(rgb[:, :, 0], rgb[:, :, 2]):
        rgb = rgb[:, :, :1]
    t = torch.from_numpy(np.ascontiguousarray(rgb)).clamp_min(0.0)
    size = min(GOBO_MAX_SIZE, max(t.shape[0], t.shape[1]))
    return _resize_square(t, size)


def _resize_square(img: torch.Tensor, size: int) -> torch.Tensor:
    if img.shape[0] == size and img.shape[1] == size:
        return img
    chw = img.permute(2, 0, 1)[None]
    out = torch.nn.functional.interpolate(chw, size=(size, size), mode="bilinear", antialias=True, align_corners=False)
    return out[0].permute(1, 2, 0).contiguous()
