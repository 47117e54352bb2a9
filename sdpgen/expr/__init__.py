"""SDP expressions: the tree, the whitelisted parser, the function registry, numeric evaluation.

``tree`` holds the immutable nodes and the walks every stage shares,
``parse`` turns model-file text into a tree (nothing is ever evaluated as
code), ``functions`` is the one registry of callable functions, and
``numeric`` evaluates a tree with C's floating-point semantics.
"""

from .functions import FUNCTION_ARITY, FUNCTIONS, STRICT_FUNCTIONS, Function
from .numeric import Lookup, Numeric, compile_numeric
from .parse import number_expression, parse_expression
from .tree import (
    MAX_DEPTH,
    MAX_EXPONENT,
    MAX_LAG,
    MAX_TEXT,
    Binary,
    Call,
    Expr,
    NamedConstant,
    Number,
    Signal,
    Table,
    TableReader,
    Unary,
    format_expression,
    signals_in,
    table_lookup,
    table_problem,
    tables_in,
)

__all__ = [
    "Number", "NamedConstant", "Signal", "Unary", "Binary", "Call", "Table", "Expr", "TableReader",
    "Function", "FUNCTIONS", "FUNCTION_ARITY", "STRICT_FUNCTIONS",
    "MAX_DEPTH", "MAX_EXPONENT", "MAX_LAG", "MAX_TEXT",
    "parse_expression", "number_expression", "signals_in", "tables_in", "table_lookup", "table_problem",
    "Lookup", "Numeric", "compile_numeric", "format_expression",
]
