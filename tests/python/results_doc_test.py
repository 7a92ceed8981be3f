"""Every number in the tables of docs/results.md and docs/synthetic.md is in the JSON it cites.

Each table is preceded (between the previous table and it) by a marker naming the committed JSON it
comes from, and, when some of its columns are not measurements, which ones and why:

    <!-- from: docs/results/a.json, docs/results/b.json; exempt: wall; why: wall time, not in the JSON -->

For each number in a body cell (header rows are not read), some numeric value of a cited JSON must
round to it at its printed precision: a percentage (a cell with '%', a column whose header ends in
', %', or a table whose caption, the line above it, says ', %', except in its first column, which
labels the rows) is 100 x the JSON's fraction; any other number is the JSON's value as is (signs included; "+-" separates a mean from its sd). The
JSON's `roc` and `reliability` arrays are not searched: hundreds of points in [0, 1] would match
almost any three-decimal figure. A table with no marker, a cited file that does not exist or does
not parse, an exempt column that the table does not have or that the marker does not justify, and a
number found in no cited JSON each fail, naming the file, the line and the number; on the committed
pages, so does a cited file that git does not track.

What it cannot see: small integers (a fold count, a tau) are found in almost any JSON, so they are
checked only weakly; and the text outside tables is not read."""
import json
import math
import os
import re
import shutil
import subprocess
import tempfile
import unittest

SOURCE_DIR = os.environ.get("SED_SOURCE_DIR", os.path.join(os.path.dirname(os.path.abspath(__file__)), "../.."))
DOCS = ("docs/results.md", "docs/synthetic.md")

# Subtrees of a report that are curves, not figures a table quotes.
SKIPPED_KEYS = frozenset(("roc", "reliability"))

MARKER = re.compile(r"<!--\s*from:(.*?)-->", re.S)
NUMBER = re.compile(r"(?<![\w.])([+-]?)(\d{1,3}(?:,\d{3})+|\d+(?:\.\d+)?)(?:e([+-]?\d+))?(?![\w.])")


class Table:
    def __init__(self, line, rows, region, caption):
        self.line = line  # 1-based line of the header row
        self.rows = rows  # [(line, [cells])], the header first, the separator row dropped
        self.region = region  # the text between the previous table and this one
        self.caption = caption


def split_row(line):
    cells = line.strip()
    if cells.startswith("|"):
        cells = cells[1:]
    if cells.endswith("|"):
        cells = cells[:-1]
    return [c.strip() for c in cells.split("|")]


def parse_tables(text):
    """The pipe tables of a markdown text, each with the text that precedes it."""
    lines = text.split("\n")
    tables = []
    i = 0
    region_start = 0
    while i < len(lines):
        if lines[i].lstrip().startswith("|") and i + 1 < len(lines) and re.match(r"^\s*\|[\s:|-]+\|\s*$", lines[i + 1]):
            start = i
            rows = [(i + 1, split_row(lines[i]))]
            i += 2
            while i < len(lines) and lines[i].lstrip().startswith("|"):
                rows.append((i + 1, split_row(lines[i])))
                i += 1
            region = "\n".join(lines[region_start:start])
            prose = [l.strip() for l in lines[region_start:start] if l.strip() and not l.strip().startswith("<!--")]
            tables.append(Table(start + 1, rows, region, prose[-1] if prose else ""))
            region_start = i
        else:
            i += 1
    return tables


def parse_marker(region):
    """(files, exempt columns, why) of the last `from:` marker in region, or None."""
    found = MARKER.findall(region)
    if not found:
        return None
    fields = {"from": "", "exempt": "", "why": ""}
    body = "from:" + found[-1]
    for part in body.split(";"):
        key, _, value = part.partition(":")
        key = key.strip().lower()
        if key in fields:
            fields[key] = value.strip()
    files = [f.strip() for f in fields["from"].split(",") if f.strip()]
    exempt = [normalise(e) for e in fields["exempt"].split(",") if e.strip()]
    return files, exempt, fields["why"]


def normalise(header):
    return re.sub(r"\s+", " ", header.replace("`", "").replace("*", "")).strip().lower()


def json_numbers(value, out):
    if isinstance(value, bool) or value is None:
        return out
    if isinstance(value, (int, float)):
        if math.isfinite(value):
            out.append(float(value))
    elif isinstance(value, dict):
        for key, item in value.items():
            if key not in SKIPPED_KEYS:
                json_numbers(item, out)
    elif isinstance(value, list):
        for item in value:
            json_numbers(item, out)
    return out


def cell_numbers(cell):
    """(text, value, decimals) of every number printed in a cell."""
    cell = cell.replace("±", " +- ").replace("+-", " +- ")
    found = []
    for m in NUMBER.finditer(cell):
        sign, digits, exponent = m.groups()
        mantissa = digits.replace(",", "")
        decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
        value = float(sign + mantissa)
        if exponent is not None:
            value *= 10.0 ** int(exponent)
            decimals -= int(exponent)
        found.append((m.group(0), value, decimals))
    return found


def rounds_to(printed, decimals, candidates, scale):
    half = 0.5 * 10.0 ** (-decimals)
    tolerance = half * (1 + 1e-9) + 1e-12
    return any(abs(v * scale - printed) <= tolerance for v in candidates)


def check_text(text, doc_name, root):
    """Every error of one markdown text, as 'doc:line: what' strings (empty when it passes)."""
    errors = []
    for table in parse_tables(text):
        where = f"{doc_name}:{table.line}"
        marker = parse_marker(table.region)
        if marker is None:
            errors.append(f"{where}: table without a '<!-- from: FILE.json -->' marker naming the JSON it comes from")
            continue
        files, exempt, why = marker
        if not files:
            errors.append(f"{where}: the marker cites no file")
            continue
        values = []
        for name in files:
            path = os.path.join(root, name)
            if not os.path.isfile(path):
                errors.append(f"{where}: cites {name}, which does not exist")
                continue
            try:
                with open(path) as f:
                    json_numbers(json.load(f), values)
            except (ValueError, UnicodeDecodeError) as e:
                errors.append(f"{where}: cites {name}, which is not JSON ({e})")
        header = [normalise(h) for h in table.rows[0][1]]
        for column in exempt:
            if column not in header:
                errors.append(f"{where}: exempt column '{column}' is not a column of the table ({header})")
        if exempt and not why:
            errors.append(f"{where}: exempt columns {exempt} without a 'why:' saying why they are not measurements")
        caption_percent = ", %" in table.caption
        for line, cells in table.rows[1:]:
            for index, cell in enumerate(cells):
                column = header[index] if index < len(header) else ""
                if column in exempt:
                    continue
                percent = "%" in cell or (caption_percent and index > 0) or re.search(r",\s*%\s*$", column) is not None
                for text_number, printed, decimals in cell_numbers(cell):
                    if not rounds_to(printed, decimals, values, 100.0 if percent else 1.0):
                        kind = "a percentage (100 x a fraction)" if percent else "a value"
                        errors.append(f"{doc_name}:{line}: {text_number} (column '{column}') is not {kind} of "
                                      f"{', '.join(files)} at its printed precision")
    return errors


def check_doc(relative_path, root=SOURCE_DIR):
    with open(os.path.join(root, relative_path)) as f:
        return check_text(f.read(), relative_path, root)


class CheckerTest(unittest.TestCase):
    """The checker on made-up documents: it fails where it must (the negative controls)."""

    def setUp(self):
        self.root = tempfile.mkdtemp(prefix="results_doc_")
        os.makedirs(os.path.join(self.root, "r"))
        with open(os.path.join(self.root, "r", "run.json"), "w") as f:
            json.dump({"accuracy": {"mean": 0.75453, "sd": 0.04612}, "auc": {"mean": 0.83214},
                       "confusion": {"tn": 15961.8}, "delta": -0.02652, "roc": [[0.0, 0.0], [0.5123, 0.9]],
                       "seconds": 85.2}, f)
        self.good = ("**One run**\n\n"
                     "<!-- from: r/run.json; exempt: wall; why: the wall time is not in the JSON -->\n\n"
                     "| model | balanced accuracy | AUC | tn | delta | wall |\n"
                     "|---|---|---|---|---|---|\n"
                     "| lstm | 75.45 +- 4.61 % | 0.832 | 15,962 | -0.027 | about 7 min |\n")

    def tearDown(self):
        shutil.rmtree(self.root, ignore_errors=True)

    def check(self, text):
        return check_text(text, "doc.md", self.root)

    def test_a_faithful_table_passes(self):
        self.assertEqual(self.check(self.good), [])

    def test_an_altered_number_fails_naming_its_line_and_number(self):
        errors = self.check(self.good.replace("0.832", "0.833"))
        self.assertEqual(len(errors), 1, errors)
        self.assertIn("doc.md:7: 0.833", errors[0])

    def test_an_altered_percentage_and_sd_fail(self):
        self.assertIn("doc.md:7: 75.46", self.check(self.good.replace("75.45", "75.46"))[0])
        self.assertIn("doc.md:7: 4.62", self.check(self.good.replace("4.61", "4.62"))[0])

    def test_a_percentage_is_not_the_fraction_itself(self):
        # 0.75 printed as a percentage would be 0.75 %, not 75 %.
        self.assertTrue(self.check(self.good.replace("75.45 +- 4.61 %", "0.75 %")))

    def test_the_sign_counts(self):
        self.assertTrue(self.check(self.good.replace("-0.027", "+0.027")))

    def test_a_curve_point_is_not_a_figure(self):
        self.assertTrue(self.check(self.good.replace("0.832", "0.512")))

    def test_a_table_without_marker_fails(self):
        errors = self.check(self.good.replace("<!-- from: r/run.json; exempt: wall; why: the wall time is not in the JSON -->", ""))
        self.assertEqual(len(errors), 1, errors)
        self.assertIn("doc.md:5: table without", errors[0])

    def test_a_marker_covers_only_the_next_table(self):
        text = self.good + "\n" + self.good.split("\n", 4)[4]  # the same table again, without its marker
        errors = self.check(text)
        self.assertEqual(len(errors), 1, errors)
        self.assertIn("table without", errors[0])

    def test_a_missing_file_fails(self):
        errors = self.check(self.good.replace("r/run.json", "r/gone.json"))
        self.assertTrue(any("r/gone.json, which does not exist" in e for e in errors), errors)

    def test_an_exempt_column_needs_a_reason_and_must_exist(self):
        self.assertTrue(self.check(self.good.replace("; why: the wall time is not in the JSON", "")))
        self.assertTrue(self.check(self.good.replace("exempt: wall", "exempt: wall, epochs")))

    def test_an_unexempted_estimate_fails(self):
        errors = self.check(self.good.replace("; exempt: wall; why: the wall time is not in the JSON", ""))
        self.assertEqual(len(errors), 1, errors)
        self.assertIn("7 (column 'wall')", errors[0])

    def test_a_percent_caption_covers_the_cells_not_the_row_labels(self):
        with open(os.path.join(self.root, "r", "grid.json"), "w") as f:
            json.dump({"taus": [0.0, 5.0], "accuracy": [[0.7513, None], [0.7090, 0.7702]]}, f)
        grid = ("**LSTM, balanced accuracy, %**\n\n<!-- from: r/grid.json -->\n\n"
                "| tau \\ eta | 0 | 5 |\n|---|---|---|\n| 0 | 75.13 | - |\n| 5 | 70.90 | 77.02 |\n")
        self.assertEqual(self.check(grid), [])
        errors = self.check(grid.replace("| 5 | 70.90", "| 6 | 70.90"))
        self.assertEqual(len(errors), 1, errors)
        self.assertIn("doc.md:8: 6 (column 'tau \\ eta')", errors[0])
        self.assertIn("doc.md:8: 0.7090", self.check(grid.replace("70.90", "0.7090"))[0])

    def test_numbers_are_read_as_printed(self):
        self.assertEqual([n[1:] for n in cell_numbers("75.45 +- 4.61 %")], [(75.45, 2), (4.61, 2)])
        self.assertEqual([n[1:] for n in cell_numbers("229,955; 2/2, 3/3")],
                         [(229955.0, 0), (2.0, 0), (2.0, 0), (3.0, 0), (3.0, 0)])
        self.assertEqual([n[1:] for n in cell_numbers("0.43-0.71, -0.027 [+0.5]")],
                         [(0.43, 2), (0.71, 2), (-0.027, 3), (0.5, 1)])
        self.assertEqual([n[1:] for n in cell_numbers("lr 1e-3, u0035, `heatmap_2`")], [(0.001, 3)])


class DocsTest(unittest.TestCase):
    """The committed pages."""

    def test_every_table_number_is_in_the_json_it_cites(self):
        for doc in DOCS:
            with self.subTest(doc=doc):
                errors = check_doc(doc)
                self.assertEqual(errors, [], "\n" + "\n".join(errors))

    def test_every_cited_json_is_committed(self):
        # A file that exists only in one worktree would pass the check above and be gone for readers.
        if subprocess.run(["git", "-C", SOURCE_DIR, "rev-parse"], capture_output=True).returncode != 0:
            self.skipTest("the source folder is not a git checkout")
        cited = set()
        for doc in DOCS:
            with open(os.path.join(SOURCE_DIR, doc)) as f:
                for table in parse_tables(f.read()):
                    marker = parse_marker(table.region)
                    cited.update(marker[0] if marker else [])
        untracked = [name for name in sorted(cited) if subprocess.run(
            ["git", "-C", SOURCE_DIR, "ls-files", "--error-unmatch", name], capture_output=True).returncode != 0]
        self.assertEqual(untracked, [], "cited but not committed")

    def test_the_pages_have_tables_to_check(self):
        # A page whose tables were all dropped (or a parser that sees none) would pass vacuously.
        with open(os.path.join(SOURCE_DIR, "docs/results.md")) as f:
            self.assertGreaterEqual(len(parse_tables(f.read())), 10)


if __name__ == "__main__":
    unittest.main()
