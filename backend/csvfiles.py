"""Reading an uploaded CSV (rosters, parameter imports): one reader, clear 422s, never a 500.

- Quoting is RFC 4180 as Excel and LibreOffice write it: a field in double quotes, a quote inside
  it doubled (``"Anna ""Ann"" Berg"``, ``"O""Brien, Sean"``). It is not guessed: ``csv.Sniffer``
  guesses ``doublequote`` from the sample, and from a header line without quotes it guesses wrong
  (``"Anna ""Ann"" Berg"`` came out as ``Anna "Ann"" Berg"``).
- The delimiter (``,``, ``;`` as spreadsheets in decimal-comma locales save, or tab) is the one
  that splits the header line into the expected first column and the most columns; the header is
  where the columns are defined, and a delimiter inside quoted values further down cannot fool it.
- Line endings: ``\\r\\n``, ``\\n`` and old-Mac ``\\r`` alike (``newline=""``, as the csv docs ask).
- A file that is not text (a PNG, a spreadsheet's binary format) or a cell over the csv module's
  field limit is a 422 naming ``file``, not an ``_csv.Error`` escaping as a 500.
"""

from __future__ import annotations

import csv
import io

from backend.errors import ApiError

DELIMITERS = (",", ";", "\t")
FIELD_LIMIT = csv.field_size_limit()  # 131072 characters: longer is no roster name or parameter value


# Cells a spreadsheet would run as a formula start with one of these (OWASP "CSV injection": = + - @,
# tab, CR; LF and the full-width forms too, which some spreadsheets normalise). Exports put a "'" in
# front; imports take our own "'" off again, so an exported file can be edited and imported back.
FORMULA_LEADS = ("=", "+", "-", "@", "\t", "\r", "\n", "\uff1d", "\uff0b", "\uff0d", "\uff20")


def _needs_escape(text: str) -> bool:
    # a formula lead, or a "'" before one (so that a value that really starts with "'-" survives the trip)
    return text.startswith(FORMULA_LEADS) or (text.startswith("'") and _needs_escape(text[1:]))


def escape_formula(text: str) -> str:
    return "'" + text if _needs_escape(text) else text


def unescape_formula(text: str) -> str:
    return text[1:] if text.startswith("'") and _needs_escape(text[1:]) else text


def _invalid(message: str) -> ApiError:
    return ApiError(422, message, fields=[{"field": "file", "message": message}])


def _looks_binary(text: str) -> bool:
    sample = text[:8192]
    controls = sum(1 for c in sample if (ord(c) < 32 and c not in "\t\n\r\f") or c == "\x7f")
    return "\x00" in text or controls > max(2, len(sample) // 100)


def _first_line(text: str) -> str:
    for line in io.StringIO(text, newline=""):
        if line.strip():
            return line
    return ""


def choose_delimiter(header_line: str, first_column: str = "username") -> str:
    """The delimiter that gives ``first_column`` as a column and the most columns in the header."""
    best, best_key = ",", (-1, -1)
    for d in DELIMITERS:
        try:
            cells = next(csv.reader([header_line], delimiter=d), [])
        except csv.Error:
            continue
        names = [c.strip().lower() for c in cells]
        key = (first_column in names, len(cells))
        if key > best_key:
            best, best_key = d, key
    return best


def read_rows(text: str, first_column: str = "username") -> list[tuple[int, list[str]]]:
    """``[(line number, cells)]`` of every row of an uploaded CSV (blank rows included)."""
    text = text.lstrip("\ufeff")
    if _looks_binary(text):
        raise _invalid("this is not a text CSV file (it contains binary data); save it from your spreadsheet "
                       "as CSV (comma- or semicolon-separated, UTF-8)")
    delimiter = choose_delimiter(_first_line(text), first_column)
    reader = csv.reader(io.StringIO(text, newline=""), dialect=csv.excel, delimiter=delimiter)
    rows: list[tuple[int, list[str]]] = []
    try:
        for cells in reader:
            rows.append((reader.line_num, cells))
    except csv.Error as exc:
        line = reader.line_num
        if "field larger than field limit" in str(exc):
            raise _invalid(f"line {line}: a cell is longer than {FIELD_LIMIT} characters") from None
        raise _invalid(f"line {line}: not a readable CSV line ({exc})") from None
    return rows
