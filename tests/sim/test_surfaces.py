"""Behaviour of the seeded synthetic surfaces (sim/surfaces.py)."""

import json
import math

import numpy as np
import pytest

from sim.surfaces import (
    SURFACE_KINDS,
    Bow,
    Bump,
    Flange,
    Plane,
    Surface,
    Twist,
    Waviness,
    random_surface,
)


def test_plane_rises_by_its_slopes_in_mm_per_m():
    plane = Plane(slope_x_mm_per_m=0.05, slope_y_mm_per_m=-0.2, offset_mm=1.0)
    h = plane.height_mm([0.0, 2000.0, 0.0], [0.0, 0.0, 500.0])
    assert h == pytest.approx([1.0, 1.1, 0.9])


def test_parabolic_bow_is_amplitude_at_the_centre_and_zero_on_the_span_circle():
    bow = Bow(amplitude_mm=0.3, span_mm=1000.0, centre_x_mm=10.0)
    h = bow.height_mm([10.0, 510.0, 10.0, 260.0], [0.0, 0.0, -500.0, 0.0])
    assert h == pytest.approx([0.3, 0.0, 0.0, 0.225])


@pytest.mark.parametrize("amplitude_mm", [0.4, -0.4])
def test_spherical_bow_matches_the_sphere_through_centre_and_rim(amplitude_mm):
    bow = Bow(amplitude_mm=amplitude_mm, span_mm=600.0, profile="spherical")
    radius_mm = (300.0**2 + 0.4**2) / (2 * 0.4)
    h = bow.height_mm([0.0, 300.0, 150.0], [0.0, 0.0, 0.0])
    expected_mid = math.sqrt(radius_mm**2 - 150.0**2) - math.sqrt(radius_mm**2 - 300.0**2)
    assert h == pytest.approx(np.sign(amplitude_mm) * np.array([0.4, 0.0, expected_mid]), abs=1e-9)


def test_twist_is_plus_minus_c_a_squared_at_the_corners():
    twist = Twist(c_mm_per_m2=0.8)
    corners_x, corners_y = [500.0, -500.0, -500.0, 500.0], [500.0, 500.0, -500.0, -500.0]
    assert twist.height_mm(corners_x, corners_y) == pytest.approx([0.2, -0.2, 0.2, -0.2])
    assert twist.height_mm([300.0, 0.0], [0.0, 300.0]) == pytest.approx([0.0, 0.0])


def test_bump_peaks_at_its_centre_and_falls_to_one_over_e_at_its_radius():
    bump = Bump(amplitude_mm=0.05, centre_x_mm=100.0, centre_y_mm=-50.0, radius_mm=40.0)
    h = bump.height_mm([100.0, 140.0, 100.0], [-50.0, -50.0, -90.0])
    assert h == pytest.approx([0.05, 0.05 / math.e, 0.05 / math.e])


def test_waviness_repeats_every_wavelength_along_its_direction():
    wave = Waviness(amplitude_mm=0.01, wavelength_mm=200.0, direction_rad=math.pi / 2, phase_rad=0.0)
    assert wave.height_mm([0.0, 0.0, 0.0, 123.0], [0.0, 50.0, 250.0, 50.0]) == pytest.approx(
        [0.0, 0.01, 0.01, 0.01], abs=1e-15)


def test_flange_heights_follow_the_harmonics_around_the_ring():
    flange = Flange(inner_radius_mm=200.0, outer_radius_mm=300.0, harmonics=((2, 0.02, 0.0),), offset_mm=0.1)
    h = flange.height_mm([250.0, 0.0, -250.0], [0.0, 250.0, 0.0])
    assert h == pytest.approx([0.12, 0.08, 0.12])


def test_flange_tilt_adds_a_plane_over_the_ring():
    flange = Flange(inner_radius_mm=200.0, outer_radius_mm=300.0, slope_x_mm_per_m=0.1)
    assert flange.height_mm([250.0, -250.0], [0.0, 0.0]) == pytest.approx([0.025, -0.025])


def test_flange_is_nan_off_the_annulus_by_default():
    flange = Flange(inner_radius_mm=200.0, outer_radius_mm=300.0)
    h = flange.height_mm([0.0, 250.0, 301.0], [0.0, 0.0, 0.0])
    assert np.isnan(h[0]) and h[1] == 0.0 and np.isnan(h[2])
    surface = Surface((flange, Plane(offset_mm=1.0)))
    assert np.isnan(surface.height_mm(0.0, 0.0))


def test_flange_can_raise_for_points_off_the_annulus():
    flange = Flange(inner_radius_mm=200.0, outer_radius_mm=300.0, outside="raise")
    assert flange.height_mm(0.0, 250.0) == 0.0
    with pytest.raises(ValueError, match="outside the flange annulus"):
        flange.height_mm([0.0, 250.0], [0.0, 0.0])


def test_surface_is_the_sum_of_its_components():
    plane, bump = Plane(offset_mm=0.5), Bump(0.1, 0.0, 0.0, 10.0)
    surface = Surface((plane,)) + bump
    x, y = np.array([[0.0, 5.0], [20.0, -3.0]]), np.array([[0.0, 1.0], [2.0, 4.0]])
    assert surface.height_mm(x, y) == pytest.approx(plane.height_mm(x, y) + bump.height_mm(x, y))
    assert surface.height_mm(x, y).shape == (2, 2)


@pytest.mark.parametrize("kind", SURFACE_KINDS)
def test_same_seed_gives_the_same_surface(kind):
    a, b = random_surface(7, kind=kind), random_surface(7, kind=kind)
    x = np.linspace(-500.0, 500.0, 41)
    assert a == b
    np.testing.assert_array_equal(a.height_mm(x, x[::-1]), b.height_mm(x, x[::-1]))


@pytest.mark.parametrize("kind", SURFACE_KINDS)
def test_different_seeds_give_different_surfaces(kind):
    assert random_surface(1, kind=kind) != random_surface(2, kind=kind)


@pytest.mark.parametrize("kind", SURFACE_KINDS)
def test_dict_round_trip_through_json_is_equal(kind):
    surface = random_surface(3, kind=kind, size_mm=800.0, amplitude_mm=0.05)
    assert Surface.from_dict(json.loads(json.dumps(surface.to_dict()))) == surface


@pytest.mark.parametrize("kind", ["plane", "bow", "twist", "bump", "waviness"])
def test_random_surface_heights_stay_within_a_few_amplitudes(kind):
    surface = random_surface(5, kind=kind, size_mm=1000.0, amplitude_mm=0.1)
    x, y = np.meshgrid(np.linspace(-500, 500, 21), np.linspace(-500, 500, 21))
    h = surface.height_mm(x, y)
    assert np.isfinite(h).all() and np.abs(h).max() <= 0.3
    assert np.ptp(h) > 0.0


def test_unknown_kinds_are_rejected():
    with pytest.raises(ValueError, match="unknown surface kind"):
        random_surface(0, kind="crater")
    with pytest.raises(ValueError, match="unknown surface component kind"):
        Surface.from_dict({"components": [{"kind": "crater"}]})


def test_disc_raises_by_delta_inside_its_radius_only():
    from sim.surfaces import Disc

    d = Disc(delta_mm=0.2, centre_x_mm=1000.0, centre_y_mm=0.0, radius_mm=300.0)
    assert d.height_mm([1000.0, 1300.0, 1301.0, 0.0], [0.0, 0.0, 0.0, 0.0]) == pytest.approx([0.2, 0.2, 0.0, 0.0])
    s = Surface((Plane(offset_mm=1.0), d))
    assert Surface.from_dict(json.loads(json.dumps(s.to_dict()))) == s
