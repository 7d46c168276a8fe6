"""The viewer's eye: cascaded Fresnel transform, its inverse, accommodation, pupil, chromatic defocus."""
