"""Networks of ShaDDR: valid-convolution generators with the style code as a bias,
PatchGAN discriminators and style code tables (torch)."""

from shaddr_core.nets.codes import StyleCodes
from shaddr_core.nets.discriminators import (
    DiscriminatorConfig,
    PatchDiscriminator,
    geometry_discriminator,
    texture_discriminator,
)
from shaddr_core.nets.generator import GeneratorConfig, ValidGenerator, count_parameters
from shaddr_core.nets.geometry import GeometryGenerator
from shaddr_core.nets.layers import bf16_supported
from shaddr_core.nets.texture import TextureGenerator

__all__ = [
    "DiscriminatorConfig",
    "GeneratorConfig",
    "GeometryGenerator",
    "PatchDiscriminator",
    "StyleCodes",
    "TextureGenerator",
    "ValidGenerator",
    "bf16_supported",
    "count_parameters",
    "geometry_discriminator",
    "texture_discriminator",
]
