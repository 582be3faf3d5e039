"""GeoJSON / KML of a drop, and the local-level chart (ground.geoexport)."""

from __future__ import annotations

import json
import math

import geojson
import numpy as np
import pytest
from fastkml import kml as fkml
from fastkml.validator import validate
from hypothesis import given, settings
from hypothesis import strategies as st
from lxml import etree
from pymap3d.vincenty import vdist

from ground.carp import Approach, Payload, Target, monte_carlo, solve_carp
from ground.errors import GroundError
from ground.geoexport import (
    DropMap,
    Ellipse,
    MapPoint,
    ellipse_scale,
    to_geojson,
    to_kml,
    write_geojson,
    write_kml,
)
from ground.predict import add_carp_to_map
from physics.geodesy import LocalChart, distance_m
from physics.wind import ConstantWind

KML_NS = "{http://www.opengis.net/kml/2.2}"


@settings(max_examples=100, deadline=None)
@given(lat=st.floats(-80, 80), lon=st.floats(-179.9, 179.9), e=st.floats(-30e3, 30e3),
       n=st.floats(-30e3, 30e3))
def test_chart_round_trip(lat: float, lon: float, e: float, n: float) -> None:
    c = LocalChart(lat, lon)
    la, lo = c.to_geodetic(e, n)
    e2, n2 = c.to_enu(la, lo)
    assert float(e2) == pytest.approx(e, abs=1e-6)
    assert float(n2) == pytest.approx(n, abs=1e-6)


@pytest.mark.parametrize("bearing", [0.0, 45.0, 90.0, 200.0])
def test_chart_distances_agree_with_vincenty(bearing: float) -> None:
    # reference: pymap3d's Vincenty inverse on the WGS84 ellipsoid (an independent geodesic)
    c = LocalChart(35.1, -79.0)
    for d in (100.0, 10_000.0):
        la, lo = c.to_geodetic(d * math.sin(math.radians(bearing)),
                               d * math.cos(math.radians(bearing)))
        ref, _ = vdist(35.1, -79.0, float(la), float(lo))
        tol = 1e-3 if d <= 100 else 1e-3 * d   # 1 mm at 100 m, 0.1 % at 10 km (module doc)
        assert float(ref) == pytest.approx(d, abs=tol)
        assert distance_m(35.1, -79.0, float(la), float(lo)) == pytest.approx(d, abs=1e-6)


def test_ellipse_scale_is_the_chi_square_quantile() -> None:
    # 2-D normal: P(r^2 <= k^2) = 1 - exp(-k^2/2); chi-square(2 dof) 90 % quantile 4.605
    assert ellipse_scale(0.9) ** 2 == pytest.approx(4.60517, rel=1e-5)
    assert ellipse_scale(0.5) ** 2 == pytest.approx(1.38629, rel=1e-5)
    with pytest.raises(GroundError):
        ellipse_scale(1.0)


def test_ellipse_ring_is_closed_ccw_and_has_its_axes() -> None:
    e = Ellipse(35.0, -79.0, 200.0, 50.0, 90.0, probability=0.5)
    ring = e.ring(72)
    assert ring[0] == ring[-1]
    c = LocalChart(35.0, -79.0)
    east, north = c.to_enu(np.array([p[1] for p in ring]), np.array([p[0] for p in ring]))
    area2 = float(np.sum(east[:-1] * north[1:] - east[1:] * north[:-1]))
    assert area2 > 0                                   # counter-clockwise (RFC 7946 3.1.6)
    k = ellipse_scale(0.5)
    assert float(np.max(np.abs(east))) == pytest.approx(200.0 * k, rel=1e-3)  # major: east
    assert float(np.max(np.abs(north))) == pytest.approx(50.0 * k, rel=1e-3)


@pytest.fixture(scope="module")
def carp_map() -> DropMap:
    pl = Payload.from_system("C-9", 112.0)
    sol = solve_carp(pl, Target(35.1, -79.0, 100.0), Approach(90.0, 130.0, 3048.0),
                     ConstantWind(10.0, 0.0))
    disp = monte_carlo(sol, ConstantWind(10.0, 0.0), None, members=200, seed=1)
    m = add_carp_to_map(DropMap("test <drop> & map"), sol, disp)
    m.points.append(MapPoint("sonde_impact", "sonde 1 predicted", 35.1, -78.95,
                             properties={"note": "a < b & c"}))
    return m


def test_geojson_is_valid_rfc7946(carp_map: DropMap, tmp_path) -> None:
    path = tmp_path / "drop.geojson"
    write_geojson(carp_map, path)
    doc = json.loads(path.read_text())
    obj = geojson.loads(json.dumps(doc))
    assert obj.is_valid, obj.errors()              # the geojson package's own validation
    kinds = [f["properties"]["kind"] for f in doc["features"]]
    for k in ("target", "release", "impact", "run_in", "ground_track", "dispersion_ellipse"):
        assert k in kinds
    target = next(f for f in doc["features"] if f["properties"]["kind"] == "target")
    assert target["geometry"]["coordinates"][:2] == [-79.0, 35.1]   # [lon, lat]
    release = next(f for f in doc["features"] if f["properties"]["kind"] == "release")
    # a 10 m/s west wind: the release point lies west of the target
    assert release["geometry"]["coordinates"][0] < -79.0
    for f in doc["features"]:
        if f["geometry"]["type"] == "Polygon":
            ring = f["geometry"]["coordinates"][0]
            assert ring[0] == ring[-1] and len(ring) >= 4


def test_kml_validates_against_the_ogc_schema(carp_map: DropMap, tmp_path) -> None:
    path = tmp_path / "drop.kml"
    write_kml(carp_map, path)
    # the OGC KML 2.2 XML schema (ogckml22.xsd, shipped with fastkml), through lxml
    assert validate(file_to_validate=path) is True
    root = etree.parse(str(path)).getroot()
    names = [e.text for e in root.iter(f"{KML_NS}name")]
    assert "test <drop> & map" in names and "CARP release point" in names
    doc = fkml.KML.parse(path)                       # and fastkml reads it back
    feats = list(doc.features[0].features)
    assert len(feats) == (len(carp_map.points) + len(carp_map.lines)
                          + len(carp_map.ellipses))


def test_kml_text_escapes_and_orders_lon_lat() -> None:
    m = DropMap("a&b")
    m.points.append(MapPoint("target", "t<1>", 35.5, -79.25))
    text = to_kml(m)
    assert "a&amp;b" in text and "t&lt;1&gt;" in text
    assert "<coordinates>-79.2500000,35.5000000</coordinates>" in text


def test_non_finite_positions_are_refused() -> None:
    m = DropMap()
    m.points.append(MapPoint("impact", "x", math.nan, 0.0))
    with pytest.raises(GroundError):
        to_geojson(m)
    with pytest.raises(GroundError):
        to_kml(m)


def test_unwritable_path_is_one_ground_error(tmp_path) -> None:
    with pytest.raises(GroundError, match="cannot write"):
        write_geojson(DropMap(), tmp_path / "missing" / "x.geojson")


@pytest.mark.parametrize("bearing", [30.0, 135.0])
def test_ellipse_major_axis_lies_along_its_compass_bearing(bearing: float) -> None:
    # orientation_deg is the compass bearing of the major axis (clockwise from north, as
    # ground.carp's Dispersion.as_json states): the ring's farthest points from the centre
    # lie at that bearing and its reciprocal, the nearest ones 90 deg off. An axis-aligned
    # ellipse (the test above, 90 deg) cannot tell a clockwise bearing from a mirrored one.
    e = Ellipse(35.0, -79.0, 200.0, 50.0, bearing, probability=0.5)
    c = LocalChart(35.0, -79.0)
    ring = e.ring(360)
    east, north = c.to_enu(np.array([p[1] for p in ring]), np.array([p[0] for p in ring]))
    r = np.hypot(east, north)
    far = np.degrees(np.arctan2(east[np.argmax(r)], north[np.argmax(r)])) % 180.0
    near = np.degrees(np.arctan2(east[np.argmin(r)], north[np.argmin(r)])) % 180.0
    assert far == pytest.approx(bearing % 180.0, abs=1.0)
    assert near == pytest.approx((bearing + 90.0) % 180.0, abs=1.0)
    assert float(r.max()) == pytest.approx(200.0 * ellipse_scale(0.5), rel=1e-3)
