"""Write ``hospital-bay-rounds.json``: hand-written keyframes of "nurse rounds" in the hospital bay
(``examples/venues/hospital-bay.yaml``, docs/spec-language.md "Lying down"): a patient lies in bed with a visitor
sitting by it; a nurse comes to the bedside and talks to the patient, takes the cup from the over-bed table,
the patient gets up and takes it standing by the bed; the nurse goes and the patient lies down again.

Run from the repository root::

    .venv/bin/python tests/data/make_hospital_bay_rounds.py
"""

from __future__ import annotations

from pathlib import Path

from snippet.io import write_snippet
from snippet.model import KeyframeDescription as F
from snippet.model import Snippet

OUT = Path(__file__).resolve().parent / "hospital-bay-rounds.json"


def build() -> Snippet:
    furniture = [("bed", "bed"), ("cabinet", "bedside cabinet"), ("table", "over-bed table"), ("chair", "chair")]
    room = [("chair", "bed", "beside"), ("cabinet", "bed", "beside"), ("table", "bed", "over")]
    visitor = [("visitor", "chair", "sit on"), ("visitor", "visitor", "sitting")]
    in_bed = [("patient", "bed", "lie on"), ("patient", "patient", "lying")]
    nurse = [("nurse", "bed", "at the bedside"), ("nurse", "nurse", "standing"), ("nurse", "patient", "talk to")]

    def frame(people, edges):
        return F.build(furniture + [(p, p) for p in people] + [("cup", "cup")], room + visitor + edges)

    k1 = frame(["patient", "visitor"], in_bed + [("visitor", "patient", "talk to"), ("patient", "visitor", "look at"),
                                                 ("cup", "table", "above")])
    k2 = frame(["patient", "visitor", "nurse"], in_bed + nurse + [("patient", "nurse", "look at"),
                                                                  ("cup", "table", "above")])
    k3 = frame(["patient", "visitor", "nurse"], in_bed + nurse + [("patient", "nurse", "look at"),
                                                                  ("nurse", "cup", "hold")])
    k4 = frame(["patient", "visitor", "nurse"], nurse + [("patient", "bed", "at the bedside"),
                                                         ("patient", "patient", "standing"), ("patient", "cup", "hold"),
                                                         ("visitor", "patient", "look at")])
    k5 = frame(["patient", "visitor"], in_bed + [("visitor", "patient", "talk to"), ("cup", "cabinet", "above")])
    return Snippet("nurse rounds", "hospital bay", (k1, k2, k3, k4, k5), None,
                   "hand-written: a patient in bed, a visitor by it; the nurse comes, gives the patient a drink "
                   "standing by the bed, and goes; the patient lies down again (docs/spec-language.md, "
                   "'Lying down'; tests/data/make_hospital_bay_rounds.py)")


if __name__ == "__main__":
    write_snippet(build(), OUT)
