"""The catalogue of the known DaISy records (:data:`RECORDS`): where each is kept, its
columns, sample time, dead time, size and MD5 (:mod:`robustid.data.datasets` describes
them and reads or downloads them)."""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["DAISY_URL", "DAISY_INDEX", "RECORDS"]


#: Where DaISy keeps its files (``<category>/<file>.dat.gz`` below it).
DAISY_URL = "https://ftp.esat.kuleuven.be/pub/SISTA/data/"
#: DaISy's index page (descriptions of every record).
DAISY_INDEX = "https://homes.esat.kuleuven.be/~smc/daisy/daisydata.html"


@dataclass(frozen=True)
class _Meta:
    daisy_id: str
    category: str
    file: str
    columns: dict
    dt: float
    delay: int | None
    n_samples: int
    md5: str
    description: str
    units: dict = field(default_factory=dict)

    @property
    def url(self) -> str:
        return f"{DAISY_URL}{self.category}/{self.file}.gz"


#: Metadata of the known records, by name (columns are 0-based).
RECORDS: dict[str, _Meta] = {
    "dryer": _Meta(
        daisy_id="96-006",
        category="mechanical",
        file="dryer.dat",
        columns={"u": 0, "y": 1},
        dt=0.08,
        delay=3,
        n_samples=1000,
        md5="966b8b32f248054988fdb82401c5fa09",
        description=(
            'Feedback PT326 "hair dryer" (DaISy 96-006): air through a tube heated by a '
            "resistor; u heater voltage (binary 3.41 / 6.41 V), y outlet air temperature "
            "(thermocouple V); dt 0.08 s (the usual value, DaISy gives none); 3 samples "
            "of dead time"
        ),
        units={"u": "V", "y": "V"},
    ),
    "heating_system": _Meta(
        daisy_id="99-001",
        category="thermic",
        file="heating_system.dat",
        columns={"time": 0, "u": 1, "y": 2},
        dt=2.0,
        delay=2,
        n_samples=801,
        md5="4196267881e75c47b7ae441955d0babe",
        description=(
            "Heating system (DaISy 99-001): a 300 W halogen lamp heating a thin steel "
            "plate; u lamp drive voltage (a staircase of five steps), y plate temperature "
            "(°C); dt 2 s; about 2 samples of dead time"
        ),
        units={"time": "s", "u": "V", "y": "°C"},
    ),
    "ballbeam": _Meta(
        daisy_id="96-004",
        category="mechanical",
        file="ballbeam.dat",
        columns={"u": 0, "y": 1},
        dt=0.1,
        delay=1,
        n_samples=1000,
        md5="519ffba869d2cb026ffb44c972f25a77",
        description=(
            "Ball and beam (DaISy 96-004), the ESAT-SISTA practicum: u beam angle, y ball "
            "position; dt 0.1 s; open-loop unstable; no transport delay beyond the sample"
        ),
    ),
    "CD_player_arm": _Meta(
        daisy_id="96-007",
        category="mechanical",
        file="CD_player_arm.dat",
        columns={"u": [0, 1], "y": [2, 3]},
        dt=1.0,
        delay=1,
        n_samples=2048,
        md5="f001b46c3dad847a67506caebd7321a7",
        description=(
            "CD-player arm (DaISy 96-007): u1, u2 actuator forces, y1, y2 tracking "
            "outputs; measured in closed loop and converted to open-loop-equivalent data; "
            "highly coloured inputs; no sample time given (1)"
        ),
    ),
    "thermic_res_wall": _Meta(
        daisy_id="96-011",
        category="thermic",
        file="thermic_res_wall.dat",
        columns={"u": [0, 1], "y": 2},
        dt=1.0,
        delay=0,
        n_samples=1680,
        md5="26dfb3c40114c76f5f125a87f0ad8a72",
        description=(
            "Heat flow density through a two-layer wall of brick and insulation (DaISy "
            "96-011): u1 internal, u2 external wall temperature, y heat flow density; no "
            "sample time given (1); the heat flow responds within the sample (direct "
            "feedthrough, delay 0)"
        ),
    ),
}
