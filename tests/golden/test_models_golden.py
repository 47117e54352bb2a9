"""Generated C of identified models: prefixed constant tables, predictions recomputed each sample."""

from __future__ import annotations

import re

import sdpgen
from sdpgen.pipeline import generate
from sdpgen.spec import spec_from_mapping

from tests.conftest import EXAMPLES
from tests.helpers.models import short_lag_mapping, table_model


def test_generated_tables_are_prefixed_static_const_and_indexed_directly_when_uniform():
    sources = generate(sdpgen.load_model(EXAMPLES / "identified_tables.toml"))
    code = sources.source
    assert "static const identified_tables_real identified_tables_table0_x[8]" in code
    assert "static const identified_tables_real identified_tables_table2_slope[5]" in code
    table0 = code.split("static identified_tables_real identified_tables_table0(", 1)[1].split("\n}\n", 1)[0]
    table2 = code.split("static identified_tables_real identified_tables_table2(", 1)[1].split("\n}\n", 1)[0]
    assert "while (high - low > 1)" in table0  # non-uniform breakpoints: binary search
    assert "direct index" in table2 and "while" not in table2  # uniform: direct index
    assert "malloc" not in code
    single = generate(table_model("float"))
    assert "static const identified_tables_real identified_tables_table2_v[6] = { 0.59999999999999998f," in single.source
    assert "typedef float identified_tables_real;" in single.header


def test_sdp_values_that_use_predictions_are_recomputed_each_sample():
    code = generate(spec_from_mapping(short_lag_mapping("model"))).source
    gains = code.split("static inline void short_lags_gains(", 1)[1].split("\n}\n", 1)[0]
    gains = re.sub(r"/\*.*?\*/", "", gains, flags=re.S)
    # a1 = -0.6 + 0.2 tanh(y[k-1]) is needed at shifts 1 (measured), 2 and 3 (predicted):
    # three tanh per sample, not one value carried across samples
    assert gains.count("tanh(") == 3
    assert "const short_lags_real yhat1 =" in gains and "const short_lags_real yhat2 =" in gains
