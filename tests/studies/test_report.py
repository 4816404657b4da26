"""The report in its quick form: every section, table and figure is produced."""
import re

from cfgstts_ros.studies.__main__ import main


def test_quick_report_writes_every_section_and_figure(tmp_path):
    assert main(["report", "--quick", "--docs", str(tmp_path), "--quiet"]) == 0
    md = (tmp_path / "REPRODUCTION.md").read_text()
    for head in ("Largest gaps", "1. Natural frequencies", "2. Rated condition",
                 "3. Speed sweep", "4. Parameter studies", "Fig. 20", "Fig. 21", "Fig. 22",
                 "Fig. 23", "Fig. 24", "findings"):
        assert head in md, head
    figs = re.findall(r"\]\((figures/[^)]+)\)", md)
    assert len(figs) >= 12
    for f in figs:
        assert (tmp_path / f).stat().st_size > 10000, f
    assert not re.search(r"\bnan\b", md, re.I)          # every number was computed
    # Table 4: one row per order
    assert len(re.findall(r"^\| (\d+) \| [\d.]+ \| [\d.]+ \|", md, re.M)) == 18
    # the opposed refit is written as a model file load_params accepts
    from cfgstts_ros.model import load_params
    q = load_params(tmp_path / "figures" / "opposed_fitted_model.yaml")
    assert q.geometry.variant == "opposed"
