"""Payload against the Ames immobilised share and α*: the risk models and the truth, per robot.

For each robot (wheeled, RHex) and payload (0, 20, 40, 60, 80, 100 kg), on the 24 cells of
the Ames table (Table A.1, steady state on uniform ground):

- the truth's α* (``make_vehicle(...).critical_alpha_ncm3()``, a scan to 0.5 %) and the
  share of the cells it is immobilised on, under the default soil (``truth.soil: bekker``)
  and the lab's twin (``chrono_twin``, on the twin's own cell values);
- the risk model's α* and its share, on the true cells and on the crawling scout's
  noise-free reading of them (what a perfect scout maps);
- the cell agreement of model and truth: the fraction of cells both call immobilised or
  both call mobile (the model on the true cells, the default soil).

Nothing is fitted here or anywhere in either physics (``docs/physics/calibration.md``). The
paper's Fig. 4A/B shares at 60 kg (wheeled 63 %, RHex 28 %) are printed beside.

Run: ``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/truth_payload.py`` (~10 s)
Last line: ``RESULT wheeled_share_0kg=… wheeled_share_60kg=… wheeled_share_100kg=…
rhex_share_40kg=… rhex_share_80kg=… wheeled_alpha_ratio_100_0=… model_truth_agreement=…``
(the truth's figures, default soil; the agreement is the mean over robots and payloads).
"""

from __future__ import annotations

import numpy as np

from _harness import pin_threads, result
from lsrc_env.robots import get_rover, make_vehicle
from lsrc_env.scenarios.ames_chrono import CHRONO_TWIN_TABLE_NCM3
from lsrc_env.scenarios.ames_lhs1 import AMES_LHS1_TABLE_NCM3
from lsrc_env.sensing import apparent_alpha_ncm3

AMES = np.asarray(AMES_LHS1_TABLE_NCM3, dtype=float)
TWIN = np.asarray(CHRONO_TWIN_TABLE_NCM3, dtype=float)
PAYLOADS_KG = (0.0, 20.0, 40.0, 60.0, 80.0, 100.0)
ROBOTS = ("wheeled", "rhex")
PAPER_60KG = {"wheeled": 0.63, "rhex": 0.28}


def main() -> None:
    pin_threads(1)
    read = apparent_alpha_ncm3(AMES, gait="crawl_n_sense")
    print("Ames immobilised share of the 24 cells and alpha* [N/cm^3] against payload")
    print("  robot    payload  truth: alpha*  share  | twin soil+cells: alpha*  share  | "
          "model: alpha*  share(true cells)  share(scout reading)  | agreement")
    figures: dict[tuple[str, float], dict] = {}
    agreements = []
    for name in ROBOTS:
        for payload in PAYLOADS_KG:
            truth = make_vehicle(name, payload)
            twin = make_vehicle(name, payload, soil="chrono_twin")
            model = get_rover(name, payload)
            stuck_truth = truth.steady_state(AMES).immobilised.reshape(AMES.shape)
            stuck_model = AMES < model.critical_alpha_ncm3
            agree = float(np.mean(stuck_truth == stuck_model))
            agreements.append(agree)
            row = {"alpha": truth.critical_alpha_ncm3(), "share": float(stuck_truth.mean()),
                   "twin_alpha": twin.critical_alpha_ncm3(),
                   "twin_share": float(twin.steady_state(TWIN).immobilised.mean()),
                   "model_alpha": float(model.critical_alpha_ncm3),
                   "model_share": float(stuck_model.mean()),
                   "model_read_share": float(np.mean(read < model.critical_alpha_ncm3))}
            figures[name, payload] = row
            paper = f"  (paper {PAPER_60KG[name]:.2f})" if payload == 60.0 else ""
            print(f"  {name:7s}  {payload:5.0f} kg  {row['alpha']:13.3f}  {row['share']:5.3f}"
                  f"  | {row['twin_alpha']:23.3f}  {row['twin_share']:5.3f}  | "
                  f"{row['model_alpha']:13.3f}  {row['model_share']:17.3f}  "
                  f"{row['model_read_share']:20.3f}  | {agree:9.3f}{paper}")
    def rising(name: str, key: str) -> bool:
        values = np.diff([figures[name, p][key] for p in PAYLOADS_KG])
        return bool(np.all(values > 0) if key == "alpha" else np.all(values >= 0))

    print("\nMonotone in payload (truth, default soil): " + ", ".join(
        f"{n} alpha* {rising(n, 'alpha')} share {rising(n, 'share')}" for n in ROBOTS))
    ratio = figures["wheeled", 100.0]["alpha"] / figures["wheeled", 0.0]["alpha"]
    twin_ratio = figures["wheeled", 100.0]["twin_alpha"] / figures["wheeled", 0.0]["twin_alpha"]
    print(f"wheeled alpha*(100 kg) / alpha*(0 kg): {ratio:.2f} (twin soil {twin_ratio:.2f}); "
          f"rhex: {figures['rhex', 100.0]['alpha'] / figures['rhex', 0.0]['alpha']:.2f}")
    result(wheeled_share_0kg=f"{figures['wheeled', 0.0]['share']:.3f}",
           wheeled_share_60kg=f"{figures['wheeled', 60.0]['share']:.3f}",
           wheeled_share_100kg=f"{figures['wheeled', 100.0]['share']:.3f}",
           rhex_share_40kg=f"{figures['rhex', 40.0]['share']:.3f}",
           rhex_share_80kg=f"{figures['rhex', 80.0]['share']:.3f}",
           wheeled_alpha_ratio_100_0=f"{ratio:.3f}",
           model_truth_agreement=f"{np.mean(agreements):.3f}")


if __name__ == "__main__":
    main()
