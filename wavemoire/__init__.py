"""wavemoire: differentiable wave optics of layered, patterned, semi-transparent curved surfaces.

The public API is what this module re-exports; everything else is private. Conventions (SI units, centred grids,
dtype follows input, residual phases, carriers left out) are in docs/conventions.md.
"""

from importlib.metadata import PackageNotFoundError, version

from .app import signals as _signals

_signals.install_for_command()  # first: Ctrl-C during the imports below is the command's too (app/signals.py)

from ._sampling import SamplingWarning as SamplingWarning
from .elements.aperture import circular_aperture as circular_aperture
from .elements.aperture import rect_aperture as rect_aperture
from .elements.lens import thin_lens as thin_lens
from .eye.cdfr import cdfr as cdfr
from .eye.cdfr import eye_focal_length as eye_focal_length
from .eye.cdfr import icdfr as icdfr
from .eye.chromatic import thibos_defocus as thibos_defocus
from .eye.model import DEFAULT_EYE_LENGTH as DEFAULT_EYE_LENGTH
from .eye.model import DEFAULT_PUPIL_EDGE as DEFAULT_PUPIL_EDGE
from .eye.model import Eye as Eye
from .eye.sampling import EyeSampling as EyeSampling
from .eye.sampling import eye_sampling as eye_sampling
from .facets.facet import FacetFrame as FacetFrame
from .facets.facet import facet_frames as facet_frames
from .facets.facet import facet_normal as facet_normal
from .facets.facet import remap_spectrum as remap_spectrum
from .facets.facet import facet_spectrum as facet_spectrum
from .facets.facet import textured_facet_spectrum as textured_facet_spectrum
from .facets.mesh_field import mesh_field as mesh_field
from .facets.mesh_field import mesh_spectrum as mesh_spectrum
from .facets.texture import FourierTexture as FourierTexture
from .facets.texture import SampledTexture as SampledTexture
from .facets.texture import sampled_facet_spectrum as sampled_facet_spectrum
from .facets.texture import textured_facet as textured_facet
from .facets.triangle import triangle_spectrum as triangle_spectrum
from .color import RGB_WAVELENGTHS as RGB_WAVELENGTHS
from .color import luminance_shares as luminance_shares
from .color import srgb as srgb
from .field import Field as Field
from .layers.layer import Layer as Layer
from .layers.materials import Amplitude as Amplitude
from .layers.materials import Phase as Phase
from .layers.materials import ThinFilm as ThinFilm
from .moire.measure import moire_contrast as moire_contrast
from .moire.measure import moire_image as moire_image
from .moire.measure import spectrum_peaks as spectrum_peaks
from .layers.patterns import ITOMesh as ITOMesh
from .layers.patterns import MetalMesh as MetalMesh
from .layers.patterns import Lines as Lines
from .layers.patterns import PenTile as PenTile
from .layers.patterns import RGBStripe as RGBStripe
from .layers.plan import Plan as Plan
from .layers.render import Retina as Retina
from .layers.render import render as render
from .layers.tiles import TilePlan as TilePlan
from .layers.tiles import plan_tiles as plan_tiles
from .layers.tiles import render_tiles as render_tiles
from .layers.scene import Scene as Scene
from .layers.patch import panel_patch as panel_patch
from .moire.panel import PanelMoire as PanelMoire
from .moire.panel import render_panel as render_panel
from .moire.panel_tiles import PanelTiles as PanelTiles
from .moire.panel_tiles import panel_tiles_moire as panel_tiles_moire
from .moire.panel_tiles import plan_panel_tiles as plan_panel_tiles
from .moire.panel_tiles import render_panel_tiles as render_panel_tiles
from .mesh.panel import PanelShape as PanelShape
from .app.scene_file import default_scene as default_scene
from .app.scene_file import load_scene as load_scene
from .app.scene_file import scene_dict as scene_dict
from .layers.scene import Window as Window
from .moire.csf import contrast_sensitivity as contrast_sensitivity
from .moire.component import MoireComponent as MoireComponent
from .moire.iso import iso_limit as iso_limit
from .moire.visibility import iso_judgement as iso_judgement
from .moire.visibility import moire_peaks as moire_peaks
from .moire.visibility import visibility as visibility
from .optimizer.optimize import Design as Design
from .optimizer.optimize import optimize as optimize
from .optimizer.sweep import SweepInfo as SweepInfo
from .optimizer.sweep import sweep as sweep
from .mesh.surfaces import curved_panel as curved_panel
from .mesh.surfaces import cylindrical_cap as cylindrical_cap
from .mesh.surfaces import face_arrays as face_arrays
from .mesh.surfaces import flat_rectangle as flat_rectangle
from .mesh.surfaces import load_mesh as load_mesh
from .mesh.surfaces import spherical_cap as spherical_cap
from .propagation.fresnel import fresnel as fresnel
from .propagation.fresnel import sft_pitch as sft_pitch
from .propagation.transfer import asm as asm
from .propagation.transfer import fresnel_transfer as fresnel_transfer
from .propagation.zoom import fresnel_zoom as fresnel_zoom
from .retina.defect import line_defect as line_defect
from .retina.field import image_positions as image_positions
from .retina.field import retina_field as retina_field
from .retina.line_filter import LineFilter as LineFilter
from .retina.surface import Surface as Surface

try:
    __version__ = version("wavemoire")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0+unknown"

RENAMED = {"MoirePeak": "MoireComponent"}  # public names that were renamed (docs/conventions.md)


def __getattr__(name: str):
    if name in RENAMED:
        raise AttributeError(f"wavemoire.{name} is now wavemoire.{RENAMED[name]}: one record of a moiré component "
                             f"for the plan's beats, spectrum_peaks and moire_peaks")
    raise AttributeError(f"module 'wavemoire' has no attribute {name!r}")

__all__ = [
    "Field",
    "SamplingWarning",
    "asm",
    "fresnel",
    "fresnel_transfer",
    "fresnel_zoom",
    "sft_pitch",
    "thin_lens",
    "circular_aperture",
    "rect_aperture",
    "cdfr",
    "icdfr",
    "eye_focal_length",
    "eye_sampling",
    "EyeSampling",
    "Eye",
    "DEFAULT_EYE_LENGTH",
    "DEFAULT_PUPIL_EDGE",
    "thibos_defocus",
    "triangle_spectrum",
    "facet_spectrum",
    "facet_normal",
    "FacetFrame",
    "facet_frames",
    "remap_spectrum",
    "textured_facet_spectrum",
    "sampled_facet_spectrum",
    "textured_facet",
    "FourierTexture",
    "SampledTexture",
    "mesh_spectrum",
    "mesh_field",
    "flat_rectangle",
    "cylindrical_cap",
    "spherical_cap",
    "curved_panel",
    "load_mesh",
    "face_arrays",
    "Surface",
    "retina_field",
    "image_positions",
    "LineFilter",
    "line_defect",
    "srgb",
    "luminance_shares",
    "RGB_WAVELENGTHS",
    "Lines",
    "PenTile",
    "RGBStripe",
    "ITOMesh",
    "MetalMesh",
    "Amplitude",
    "Phase",
    "ThinFilm",
    "Layer",
    "Window",
    "Scene",
    "Plan",
    "render",
    "render_tiles",
    "plan_tiles",
    "TilePlan",
    "render_panel",
    "render_panel_tiles",
    "plan_panel_tiles",
    "panel_tiles_moire",
    "PanelTiles",
    "PanelMoire",
    "panel_patch",
    "PanelShape",
    "Retina",
    "moire_contrast",
    "moire_image",
    "spectrum_peaks",
    "load_scene",
    "default_scene",
    "scene_dict",
    "contrast_sensitivity",
    "visibility",
    "moire_peaks",
    "iso_limit",
    "iso_judgement",
    "MoireComponent",
    "sweep",
    "SweepInfo",
    "optimize",
    "Design",
]
