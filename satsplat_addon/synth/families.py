"""Design families: named generator settings.

A family fixes which shapes, layouts, sizes and finishes the sampler may draw and with what
weights. Roles:

* ``train``: families a detector may be trained on. ``known`` is the original one; eight more
  (``geo_comsat``, ``eo_smallsat``, ``cubesat``, ``deep_space``, ``electric_geo``, ``gnss``,
  ``cargo_module``, ``relay``) are each modelled on a class of real spacecraft and draw from
  the whole part library (``docs/synth.md`` describes and shows each).
* ``val``: ``weather_geo`` is held out of training entirely and scores how a detector meets a
  family it never saw (model selection may use it).
* ``test``: ``unknown`` is for testing only, never for training or choosing anything: the
  default scene and the experiment's unknown satellite belong to it. Its settings are frozen
  (the designs it gives must never change), and no training family is derived from it.

``scene.json`` and ``dataset.json`` record the family and seed. Weights are relative (they
need not sum to 1); ranges are ``(low, high)`` drawn uniformly. The fields after
``engine_face`` were added with the part library; their defaults reproduce the sampler as it
was, so ``known`` and ``unknown`` give the same designs as before.
"""

from __future__ import annotations

from dataclasses import MISSING, asdict, dataclass, field, fields

from ..errors import SatSplatError

ROLES = ("train", "val", "test")


@dataclass(frozen=True)
class FamilySettings:
    name: str
    role: str
    description: str
    bus_shapes: dict           # box / hex_prism / cylinder -> weight
    bus_width: tuple           # m: box side, or 2 x radius
    bus_aspect: tuple          # height / width
    bus_finish: dict           # mli_gold / mli_silver / white_paint / black_paint -> weight
    radiator_faces: tuple      # how many lateral faces are radiators (ints, inclusive)
    adapter_ring: float        # probability of a launch-adapter ring under the bus
    stacked_module: float      # probability of a smaller module stacked on top
    solar_layouts: dict        # two_wings / one_wing / body_mounted / disc_pair -> weight
    wing_panels: tuple         # panels per wing (ints, inclusive)
    panel_length: tuple        # m, along the boom
    panel_width: tuple         # m, across the boom
    boom_length: tuple         # m
    disc_radius: tuple         # m, circular arrays
    cell_colors: tuple         # linear RGB of the cells
    cell_gap_colors: tuple     # linear RGB of the grid between cells
    panel_backs: tuple         # material kinds for the panel backs
    antenna_kinds: dict        # dish / horn / rod / patch -> weight
    antennas: tuple            # how many (ints, inclusive)
    dish_radius: tuple         # m
    mast_length: tuple         # m (0 = dish on the bus)
    thruster_layouts: dict     # single / cluster / rcs_quads / single_rcs -> weight
    main_exit_radius: tuple    # m
    cluster_exit_radius: tuple  # m
    rcs_exit_radius: tuple     # m
    rcs_faces: tuple           # how many lateral faces carry an RCS quad (ints, inclusive)
    engine_face: str           # "bottom" (-Z) or "top" (+Z)
    # --- the part library (defaults = the original sampler)
    engine_faces: dict = field(default_factory=dict)   # bottom / top -> weight; overrides engine_face when set
    dish_depth: tuple = (0.15, 0.3)   # depth / radius of dishes (deep ~0.4, shallow ~0.1)
    dish_offset: float = 0.0          # probability that a dish is offset-fed (one feed arm)
    horn_conical: float = 0.0         # probability that a horn is conical rather than pyramidal
    whip_length: tuple = (0.8, 2.0)   # m
    helix_turns: tuple = (3, 10)      # helix antennas
    array_elements: tuple = (6, 12)   # rows / cols of a flat phased-array panel
    array_size: tuple = (0.5, 1.3)    # m, side of a phased-array panel
    boom_dish_length: tuple = (0.5, 1.5)  # m, a dish on a side boom
    apogee_exit_radius: tuple = (0.2, 0.45)  # m, apogee motors (long nozzle extensions)
    electric_kinds: dict = field(default_factory=dict)  # hall / ion -> weight (electric thruster layouts)
    electric_count: tuple = (1, 4)    # electric thrusters per design
    electric_radius: tuple = (0.06, 0.16)  # m
    star_trackers: tuple = (0, 0)     # unlabelled star-tracker heads on the bus
    extra_finishes: dict = field(default_factory=dict)  # further bus finishes drawn for stacked modules

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise SatSplatError(f"family {self.name!r}: role must be one of {ROLES}, got {self.role!r}")
        if self.engine_face not in ("top", "bottom"):
            raise SatSplatError(f"family {self.name!r}: engine_face must be 'top' or 'bottom'")
        bad = set(self.engine_faces) - {"top", "bottom"}
        if bad:
            raise SatSplatError(f"family {self.name!r}: engine_faces keys must be 'top'/'bottom', got {sorted(bad)}")

    def to_json(self) -> dict:
        """The settings; part-library fields at their defaults are left out, so the records and
        fingerprints of families that do not use them (``known``, ``unknown``) stay as they were."""
        d = asdict(self)
        for f in fields(self)[_FIRST_LIBRARY_FIELD:]:
            if d[f.name] == (f.default_factory() if f.default is MISSING else f.default):
                d.pop(f.name)
        return d


_FIRST_LIBRARY_FIELD = [f.name for f in fields(FamilySettings)].index("engine_faces")

KNOWN = FamilySettings(
    name="known", role="train",
    description="Box/hex/cylinder buses, paired or single wings of 1-4 panels on booms or body-mounted panels, "
                "dishes on masts, horns, whips, patch arrays, bell nozzles single or clustered; gold MLI dominant.",
    bus_shapes={"box": 0.5, "hex_prism": 0.3, "cylinder": 0.2},
    bus_width=(1.0, 2.4), bus_aspect=(0.7, 1.6),
    bus_finish={"mli_gold": 0.45, "mli_silver": 0.25, "white_paint": 0.2, "black_paint": 0.1},
    radiator_faces=(0, 2), adapter_ring=0.3, stacked_module=0.0,
    solar_layouts={"two_wings": 0.6, "one_wing": 0.15, "body_mounted": 0.25, "disc_pair": 0.0},
    wing_panels=(1, 4), panel_length=(0.8, 1.6), panel_width=(0.9, 1.8), boom_length=(0.3, 1.2),
    disc_radius=(1.0, 1.8),
    cell_colors=((0.015, 0.025, 0.09), (0.01, 0.012, 0.03), (0.03, 0.03, 0.12)),
    cell_gap_colors=((0.55, 0.55, 0.58), (0.3, 0.3, 0.32)),
    panel_backs=("panel_back", "white_paint"),
    antenna_kinds={"dish": 0.35, "horn": 0.2, "rod": 0.25, "patch": 0.2},
    antennas=(1, 4), dish_radius=(0.3, 0.9), mast_length=(0.1, 0.8),
    thruster_layouts={"single": 0.4, "cluster": 0.35, "single_rcs": 0.25, "rcs_quads": 0.0},
    main_exit_radius=(0.15, 0.35), cluster_exit_radius=(0.1, 0.18), rcs_exit_radius=(0.05, 0.08), rcs_faces=(1, 2),
    engine_face="bottom",
)

UNKNOWN = FamilySettings(
    name="unknown", role="test",
    description="Tall cylinder/hex buses with adapter rings and stacked modules, circular fan arrays, long single "
                "wings or body-mounted panels, patch arrays and large dishes, RCS quads and a top-mounted engine; "
                "silver MLI and black/white paint dominant, blue cells with light grids.",
    bus_shapes={"box": 0.15, "hex_prism": 0.35, "cylinder": 0.5},
    bus_width=(1.2, 2.8), bus_aspect=(1.2, 2.4),
    bus_finish={"mli_gold": 0.15, "mli_silver": 0.35, "white_paint": 0.25, "black_paint": 0.25},
    radiator_faces=(1, 2), adapter_ring=0.8, stacked_module=0.4,
    solar_layouts={"two_wings": 0.0, "one_wing": 0.3, "body_mounted": 0.3, "disc_pair": 0.4},
    wing_panels=(3, 4), panel_length=(1.0, 1.8), panel_width=(0.7, 1.2), boom_length=(1.0, 2.2),
    disc_radius=(1.0, 2.0),
    cell_colors=((0.02, 0.06, 0.22), (0.04, 0.05, 0.16)),
    cell_gap_colors=((0.8, 0.8, 0.82),),
    panel_backs=("black_paint", "aluminium"),
    antenna_kinds={"dish": 0.25, "horn": 0.2, "rod": 0.2, "patch": 0.35},
    antennas=(2, 5), dish_radius=(0.5, 1.2), mast_length=(0.0, 0.4),
    thruster_layouts={"single": 0.0, "cluster": 0.3, "single_rcs": 0.4, "rcs_quads": 0.3},
    main_exit_radius=(0.2, 0.4), cluster_exit_radius=(0.1, 0.16), rcs_exit_radius=(0.07, 0.11), rcs_faces=(2, 3),
    engine_face="top",
)

# ------------------------------------------------------------------ the part-library families
# Each is modelled on a class of real spacecraft (named in its description), not on any other
# family. Cell colours (linear RGB): blue silicon, near-black triple junction, purple-blue, and
# the grids between cells: silver interconnects, white or dark substrate.
_BLUE, _BLACK, _PURPLE = (0.02, 0.04, 0.14), (0.008, 0.01, 0.025), (0.03, 0.02, 0.10)
_DEEP_BLUE, _GREY_BLUE = (0.01, 0.03, 0.09), (0.05, 0.06, 0.09)
_SILVER_GRID, _WHITE_GRID, _DARK_GRID = (0.6, 0.6, 0.62), (0.85, 0.85, 0.85), (0.12, 0.12, 0.13)

GEO_COMSAT = FamilySettings(
    name="geo_comsat", role="train",
    description="Geostationary communications satellites (box bus, two long wings of 3-4 panels on yokes, "
                "large offset-fed reflectors, horns, an apogee motor under the bus, RCS quads; gold/black MLI "
                "with white radiators).",
    bus_shapes={"box": 0.85, "oct_prism": 0.15}, bus_width=(1.6, 3.0), bus_aspect=(0.9, 1.8),
    bus_finish={"mli_gold": 0.4, "mli_black": 0.2, "white_paint": 0.2, "osr_mirror": 0.2},
    radiator_faces=(1, 2), adapter_ring=0.7, stacked_module=0.1,
    solar_layouts={"two_wings": 0.9, "one_wing": 0.1}, wing_panels=(3, 4), panel_length=(1.2, 2.0),
    panel_width=(1.2, 2.0), boom_length=(0.6, 1.6), disc_radius=(1.0, 1.5),
    cell_colors=(_BLACK, _BLUE, _DEEP_BLUE), cell_gap_colors=(_SILVER_GRID, _DARK_GRID),
    panel_backs=("panel_back", "black_paint", "white_paint"),
    antenna_kinds={"dish": 0.45, "boom_dish": 0.2, "horn": 0.2, "rod": 0.05, "phased_array": 0.1},
    antennas=(2, 5), dish_radius=(0.6, 1.3), mast_length=(0.0, 0.5),
    thruster_layouts={"apogee_rcs": 0.6, "apogee": 0.15, "single_rcs": 0.25},
    main_exit_radius=(0.15, 0.3), cluster_exit_radius=(0.08, 0.14), rcs_exit_radius=(0.04, 0.08), rcs_faces=(2, 4),
    engine_face="bottom", dish_depth=(0.1, 0.3), dish_offset=0.7, horn_conical=0.5,
    apogee_exit_radius=(0.2, 0.4), star_trackers=(1, 2),
)

EO_SMALLSAT = FamilySettings(
    name="eo_smallsat", role="train",
    description="LEO Earth-observation smallsats (box or hex bus, one wing or body-mounted panels, X-band "
                "horns and helices, S-band patches, small hydrazine thrusters; silver/black MLI, white paint).",
    bus_shapes={"box": 0.6, "hex_prism": 0.4}, bus_width=(0.6, 1.4), bus_aspect=(0.8, 1.6),
    bus_finish={"mli_silver": 0.35, "mli_black": 0.2, "white_paint": 0.3, "aluminium": 0.15},
    radiator_faces=(0, 2), adapter_ring=0.5, stacked_module=0.0,
    solar_layouts={"one_wing": 0.45, "body_mounted": 0.35, "two_wings": 0.2}, wing_panels=(1, 3),
    panel_length=(0.5, 1.1), panel_width=(0.4, 1.0), boom_length=(0.1, 0.5), disc_radius=(0.6, 1.0),
    cell_colors=(_BLUE, _BLACK, _PURPLE), cell_gap_colors=(_SILVER_GRID, _WHITE_GRID),
    panel_backs=("panel_back", "aluminium"),
    antenna_kinds={"horn": 0.3, "helix": 0.25, "patch": 0.3, "rod": 0.15},
    antennas=(1, 4), dish_radius=(0.2, 0.4), mast_length=(0.0, 0.3),
    thruster_layouts={"single": 0.3, "cluster": 0.4, "single_rcs": 0.3},
    main_exit_radius=(0.05, 0.12), cluster_exit_radius=(0.04, 0.08), rcs_exit_radius=(0.03, 0.05), rcs_faces=(1, 2),
    engine_face="bottom", horn_conical=0.6, whip_length=(0.3, 0.9), helix_turns=(4, 12), star_trackers=(1, 3),
)

CUBESAT = FamilySettings(
    name="cubesat", role="train",
    description="CubeSats and microsats (small aluminium box, body-mounted cells and deployed wings, tape "
                "whips, patch antennas, micro thrusters and electric propulsion).",
    bus_shapes={"box": 1.0}, bus_width=(0.3, 0.6), bus_aspect=(1.0, 3.0),
    bus_finish={"aluminium": 0.5, "black_paint": 0.25, "white_paint": 0.25},
    radiator_faces=(0, 1), adapter_ring=0.0, stacked_module=0.0,
    solar_layouts={"body_mounted": 0.4, "two_wings": 0.45, "one_wing": 0.15}, wing_panels=(1, 3),
    panel_length=(0.3, 0.7), panel_width=(0.25, 0.5), boom_length=(0.0, 0.1), disc_radius=(0.4, 0.6),
    cell_colors=(_BLACK, _PURPLE, _BLUE), cell_gap_colors=(_WHITE_GRID, _DARK_GRID, _SILVER_GRID),
    panel_backs=("panel_back", "black_paint"),
    antenna_kinds={"rod": 0.4, "patch": 0.4, "helix": 0.1, "horn": 0.1},
    antennas=(1, 4), dish_radius=(0.1, 0.2), mast_length=(0.0, 0.1),
    thruster_layouts={"single": 0.3, "electric": 0.35, "cluster": 0.35},
    main_exit_radius=(0.02, 0.05), cluster_exit_radius=(0.015, 0.035), rcs_exit_radius=(0.015, 0.03),
    rcs_faces=(1, 1), engine_face="bottom", whip_length=(0.3, 0.8), helix_turns=(3, 6),
    electric_kinds={"hall": 0.4, "ion": 0.6}, electric_count=(1, 2), electric_radius=(0.03, 0.06),
    star_trackers=(0, 1),
)

DEEP_SPACE = FamilySettings(
    name="deep_space", role="train",
    description="Deep-space probes (cylinder or octagonal bus, a large high-gain dish, magnetometer booms, "
                "a main engine with RCS clusters; gold and black MLI).",
    bus_shapes={"cylinder": 0.4, "oct_prism": 0.4, "hex_prism": 0.2}, bus_width=(1.2, 2.6), bus_aspect=(0.6, 1.4),
    bus_finish={"mli_gold": 0.45, "mli_black": 0.35, "kapton_amber": 0.2},
    radiator_faces=(0, 2), adapter_ring=0.8, stacked_module=0.3,
    solar_layouts={"two_wings": 0.6, "one_wing": 0.2, "disc_pair": 0.2}, wing_panels=(2, 4),
    panel_length=(1.0, 2.0), panel_width=(0.8, 1.6), boom_length=(0.3, 1.2), disc_radius=(1.0, 1.8),
    cell_colors=(_BLACK, _BLUE), cell_gap_colors=(_SILVER_GRID, _DARK_GRID),
    panel_backs=("panel_back", "mli_gold"),
    antenna_kinds={"dish": 0.45, "rod": 0.25, "horn": 0.15, "patch": 0.15},
    antennas=(2, 4), dish_radius=(0.6, 1.4), mast_length=(0.0, 0.6),
    thruster_layouts={"single_rcs": 0.5, "cluster_rcs": 0.3, "apogee_rcs": 0.2},
    main_exit_radius=(0.15, 0.35), cluster_exit_radius=(0.06, 0.12), rcs_exit_radius=(0.03, 0.07), rcs_faces=(2, 4),
    engine_face="bottom", engine_faces={"bottom": 0.7, "top": 0.3}, dish_depth=(0.2, 0.45),
    whip_length=(1.5, 3.0), star_trackers=(1, 2),
)

ELECTRIC_GEO = FamilySettings(
    name="electric_geo", role="train",
    description="All-electric geostationary buses (box bus with white radiators and optical solar reflectors, "
                "two wings, Hall or gridded ion thrusters, flat phased arrays and reflectors; silver MLI).",
    bus_shapes={"box": 0.8, "oct_prism": 0.2}, bus_width=(1.4, 2.6), bus_aspect=(1.0, 2.0),
    bus_finish={"white_paint": 0.35, "osr_mirror": 0.3, "mli_silver": 0.35},
    radiator_faces=(1, 2), adapter_ring=0.6, stacked_module=0.0,
    solar_layouts={"two_wings": 1.0}, wing_panels=(2, 4), panel_length=(1.0, 1.8), panel_width=(1.0, 1.8),
    boom_length=(0.4, 1.4), disc_radius=(1.0, 1.5),
    cell_colors=(_DEEP_BLUE, _BLACK, _GREY_BLUE), cell_gap_colors=(_WHITE_GRID, _SILVER_GRID),
    panel_backs=("white_paint", "panel_back"),
    antenna_kinds={"phased_array": 0.35, "dish": 0.3, "horn": 0.2, "boom_dish": 0.15},
    antennas=(2, 4), dish_radius=(0.5, 1.0), mast_length=(0.0, 0.3),
    thruster_layouts={"electric": 0.5, "electric_rcs": 0.5},
    main_exit_radius=(0.1, 0.2), cluster_exit_radius=(0.06, 0.1), rcs_exit_radius=(0.03, 0.06), rcs_faces=(1, 3),
    engine_face="bottom", dish_offset=0.4, electric_kinds={"hall": 0.6, "ion": 0.4}, electric_count=(2, 4),
    electric_radius=(0.08, 0.18), star_trackers=(1, 2),
)

GNSS = FamilySettings(
    name="gnss", role="train",
    description="Navigation satellites (box bus, a nadir panel of helix arrays or a flat phased array, two "
                "wings on long yokes, whips, small thrusters; gold/black MLI).",
    bus_shapes={"box": 0.9, "hex_prism": 0.1}, bus_width=(1.2, 2.2), bus_aspect=(0.9, 1.5),
    bus_finish={"mli_gold": 0.35, "mli_black": 0.3, "kapton_amber": 0.15, "white_paint": 0.2},
    radiator_faces=(0, 2), adapter_ring=0.4, stacked_module=0.0,
    solar_layouts={"two_wings": 1.0}, wing_panels=(1, 3), panel_length=(1.0, 1.8), panel_width=(0.8, 1.6),
    boom_length=(0.8, 2.0), disc_radius=(1.0, 1.5),
    cell_colors=(_BLACK, _BLUE), cell_gap_colors=(_SILVER_GRID, _DARK_GRID),
    panel_backs=("panel_back", "black_paint"),
    antenna_kinds={"helix": 0.4, "phased_array": 0.25, "rod": 0.15, "patch": 0.2},
    antennas=(2, 6), dish_radius=(0.3, 0.6), mast_length=(0.0, 0.3),
    thruster_layouts={"cluster": 0.5, "single_rcs": 0.3, "single": 0.2},
    main_exit_radius=(0.08, 0.2), cluster_exit_radius=(0.05, 0.1), rcs_exit_radius=(0.03, 0.06), rcs_faces=(1, 3),
    engine_face="bottom", helix_turns=(5, 14), array_elements=(4, 10), whip_length=(0.5, 1.5),
    star_trackers=(0, 2),
)

CARGO_MODULE = FamilySettings(
    name="cargo_module", role="train",
    description="Cargo vehicles and service modules (long cylinder buses with docking adapters, fan-shaped "
                "circular arrays or wings, RCS quads around the hull, a main engine; white paint and "
                "silver MLI).",
    bus_shapes={"cylinder": 0.75, "oct_prism": 0.25}, bus_width=(1.8, 3.4), bus_aspect=(1.0, 2.2),
    bus_finish={"white_paint": 0.4, "mli_silver": 0.35, "aluminium": 0.25},
    radiator_faces=(0, 2), adapter_ring=0.9, stacked_module=0.5,
    solar_layouts={"disc_pair": 0.5, "two_wings": 0.5}, wing_panels=(2, 4), panel_length=(1.0, 1.8),
    panel_width=(0.8, 1.4), boom_length=(0.3, 1.0), disc_radius=(1.2, 2.2),
    cell_colors=(_BLUE, _BLACK, _DEEP_BLUE), cell_gap_colors=(_SILVER_GRID, _WHITE_GRID),
    panel_backs=("white_paint", "panel_back", "aluminium"),
    antenna_kinds={"rod": 0.3, "patch": 0.3, "dish": 0.2, "horn": 0.2},
    antennas=(2, 5), dish_radius=(0.3, 0.7), mast_length=(0.2, 1.0),
    thruster_layouts={"rcs_quads": 0.4, "single_rcs": 0.35, "cluster_rcs": 0.25},
    main_exit_radius=(0.2, 0.45), cluster_exit_radius=(0.08, 0.16), rcs_exit_radius=(0.05, 0.1), rcs_faces=(2, 4),
    engine_face="bottom", engine_faces={"bottom": 0.6, "top": 0.4}, horn_conical=0.5, whip_length=(0.8, 2.2),
)

RELAY = FamilySettings(
    name="relay", role="train",
    description="Data-relay satellites (box or hex bus, two large dishes on side booms, horns, two wings; "
                "gold and black MLI, a bipropellant engine with RCS quads).",
    bus_shapes={"box": 0.6, "hex_prism": 0.4}, bus_width=(1.4, 2.6), bus_aspect=(0.8, 1.4),
    bus_finish={"mli_gold": 0.35, "mli_black": 0.25, "white_paint": 0.2, "mli_silver": 0.2},
    radiator_faces=(1, 2), adapter_ring=0.5, stacked_module=0.15,
    solar_layouts={"two_wings": 0.8, "one_wing": 0.2}, wing_panels=(2, 4), panel_length=(1.0, 1.8),
    panel_width=(1.0, 1.8), boom_length=(0.4, 1.2), disc_radius=(1.0, 1.5),
    cell_colors=(_BLUE, _PURPLE, _BLACK), cell_gap_colors=(_SILVER_GRID, _WHITE_GRID),
    panel_backs=("panel_back", "black_paint"),
    antenna_kinds={"boom_dish": 0.4, "dish": 0.25, "horn": 0.25, "helix": 0.1},
    antennas=(2, 5), dish_radius=(0.6, 1.4), mast_length=(0.0, 0.6),
    thruster_layouts={"single_rcs": 0.5, "apogee_rcs": 0.3, "rcs_quads": 0.2},
    main_exit_radius=(0.12, 0.28), cluster_exit_radius=(0.06, 0.12), rcs_exit_radius=(0.04, 0.08), rcs_faces=(2, 3),
    engine_face="bottom", dish_depth=(0.12, 0.4), dish_offset=0.3, horn_conical=0.3,
    boom_dish_length=(0.8, 2.0), star_trackers=(0, 2),
)

# The validation family: held out of training; a detector meets it as it would a new class of spacecraft.
WEATHER_GEO = FamilySettings(
    name="weather_geo", role="val",
    description="Geostationary weather satellites (held out: the validation family). Box bus, a single long "
                "wing, an imager radiator, whips, helices and horns, a small engine with RCS quads, black and "
                "silver MLI.",
    bus_shapes={"box": 0.7, "oct_prism": 0.3}, bus_width=(1.4, 2.4), bus_aspect=(1.0, 1.8),
    bus_finish={"mli_black": 0.35, "mli_silver": 0.3, "white_paint": 0.2, "mli_gold": 0.15},
    radiator_faces=(1, 2), adapter_ring=0.5, stacked_module=0.2,
    solar_layouts={"one_wing": 0.7, "two_wings": 0.3}, wing_panels=(2, 4), panel_length=(1.0, 1.8),
    panel_width=(0.9, 1.5), boom_length=(0.5, 1.5), disc_radius=(1.0, 1.5),
    cell_colors=(_BLACK, _DEEP_BLUE), cell_gap_colors=(_SILVER_GRID, _DARK_GRID),
    panel_backs=("panel_back", "black_paint"),
    antenna_kinds={"rod": 0.25, "helix": 0.2, "horn": 0.2, "dish": 0.2, "patch": 0.15},
    antennas=(2, 5), dish_radius=(0.3, 0.8), mast_length=(0.0, 0.6),
    thruster_layouts={"single_rcs": 0.5, "rcs_quads": 0.3, "cluster": 0.2},
    main_exit_radius=(0.1, 0.25), cluster_exit_radius=(0.06, 0.12), rcs_exit_radius=(0.03, 0.07), rcs_faces=(1, 3),
    engine_face="bottom", horn_conical=0.4, dish_offset=0.2, star_trackers=(1, 2),
)

FAMILIES: dict[str, FamilySettings] = {f.name: f for f in (
    KNOWN, GEO_COMSAT, EO_SMALLSAT, CUBESAT, DEEP_SPACE, ELECTRIC_GEO, GNSS, CARGO_MODULE, RELAY, WEATHER_GEO, UNKNOWN)}
TRAIN_FAMILIES = tuple(n for n, f in FAMILIES.items() if f.role == "train")
VAL_FAMILIES = tuple(n for n, f in FAMILIES.items() if f.role == "val")
TEST_FAMILIES = tuple(n for n, f in FAMILIES.items() if f.role == "test")


def get_family(name: str) -> FamilySettings:
    try:
        return FAMILIES[name]
    except KeyError:
        raise SatSplatError(f"unknown design family {name!r} (known: {', '.join(FAMILIES)})") from None
