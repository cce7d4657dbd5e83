"""Parse .skill source into the typed AST; syntax errors become readable SkillErrors."""

from __future__ import annotations

import dataclasses
import difflib
import re
from collections.abc import Iterator
from functools import cache

from lark import Lark, Token
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken
from lark.lexer import PatternStr

from skilllang.syntax import ast
from skilllang.syntax.diagnostics import Diagnostic, SkillErrors
from skilllang.syntax.resources import data_path
from skilllang.syntax.transform import ToAst

# How a person reads the grammar's named terminals.
TERMINAL_WORDS: dict[str, str] = {
    "NAME": "a name",
    "VIRTUAL_TERM": "a virtual term such as <lo> or <hi>",
    "NUMBER": "a number",
    "UNIT": "a unit such as N or mm",
    "COMPARE": "a comparison such as < or >",
    "PLUSMINUS": "'+' or '-'",
    "UNKNOWN": "'?'",
    "IF": "'IF'",
    "AND": "'AND'",
    "THEN": "'THEN'",
    "IS": "'IS'",
    "$END": "the end of the file",
    "VBAR": "'|'",
}
# Words from FCL / fuzzylite that this language leaves out on purpose, and why.
ABSENT: dict[str, str] = {
    **dict.fromkeys(("very", "somewhat", "extremely", "slightly", "seldom", "any"),
                    "hedges are deliberately absent: they would break the partition of unity; "
                    "use a finer partition (docs/language.md, 'Coming from FCL')"),
    "with": "rule weights are deliberately absent: a vertex's value is its weight",
    "or": "there is no OR: write one rule per combination (an input left out means any term)",
    "not": "there is no NOT: write the rules for the other terms",
}
# Characters that typeset text (a PDF, a word processor, these docs' prose) puts where the
# language has an ASCII one.
LOOKALIKES: dict[str, str] = {"\u2212": "-", "\u2013": "-", "\u2014": "-", "\u00b7": "*",
                              "\u22c5": "*", "\u00d7": "*", "\u2264": "<=", "\u2265": ">="}
_MAX_EXPECTED = 16  # beyond this the list stops helping


class WordBoundaries:
    """A pass-through post-lexer whose only job is `always_accept`: NAME is lexed in every
    parser state, so a keyword never matches the start of a longer word (`untill` is a name,
    not `until` + `l`); names equal to a keyword expected there are still retyped to it."""

    always_accept = ("NAME",)

    def process(self, stream: Iterator[Token]) -> Iterator[Token]:
        return stream


@cache
def _lark() -> Lark:
    """The LALR parser, built once per process from the grammar file (it is immutable)."""
    grammar = data_path("grammar/skill.lark").read_text(encoding="utf-8")
    return Lark(grammar, parser="lalr", propagate_positions=True, maybe_placeholders=False,
                postlex=WordBoundaries())


def _describe(name: str, parser: Lark) -> str:
    if name in TERMINAL_WORDS:
        return TERMINAL_WORDS[name]
    try:
        pattern = parser.get_terminal(name).pattern
    except KeyError:
        return name.lower()
    if isinstance(pattern, PatternStr):
        return f"'{pattern.value}'"
    return name.lower()


# Keyword families that are summarised in one phrase when several of them are expected.
GROUPS: tuple[tuple[str, frozenset[str]], ...] = (
    ("a new declaration", frozenset({"skill", "scenario", "input", "output", "controller",
                                     "task", "sequence", "curriculum", "main"})),
    ("another subtask", frozenset({"approach", "spiral_search", "notch_find", "screw_in",
                                   "move", "rotate", "hold", "open", "close", "wait",
                                   "terminate", "do"})),
    ("a guard", frozenset({"until", "fail"})),
)


def expected_words(names: set[str] | frozenset[str], parser: Lark) -> str:
    """`expected a number, 'order' or 'terms'`: words first, then keywords, then families."""
    words = {_describe(n, parser) for n in names}
    families = []
    for phrase, members in GROUPS:
        quoted = {f"'{m}'" for m in members}
        present = words & quoted
        if len(present) >= 2:
            words -= present
            listed = sorted(w.strip("'") for w in present)
            shown = ", ".join(listed[:3]) + (", ..." if len(listed) > 3 else "")
            families.append(f"{phrase} ({shown})")
    ordered = sorted(words, key=lambda w: (w.startswith("'"), w)) + families
    if not ordered:
        return ""
    if len(ordered) > _MAX_EXPECTED:
        ordered = ordered[:_MAX_EXPECTED] + ["..."]
        return "expected one of " + ", ".join(ordered)
    if len(ordered) == 1:
        return "expected " + ordered[0]
    return "expected " + ", ".join(ordered[:-1]) + " or " + ordered[-1]


def _near_keyword(text: str, accepts: set[str] | frozenset[str], parser: Lark) -> str:
    """` (did you mean 'approach'?)` when a mistyped word is close to an expected keyword."""
    keywords = []
    for name in accepts:
        try:
            pattern = parser.get_terminal(name).pattern
        except KeyError:
            continue
        if isinstance(pattern, PatternStr) and pattern.value.isidentifier():
            keywords.append(pattern.value)
    close = difflib.get_close_matches(text, keywords, n=1, cutoff=0.7)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _accepts_before(text: str, pos: int | None, parser: Lark) -> set[str] | None:
    """The terminals the parser accepts after `text[:pos]` (exact: it replays the parse)."""
    if pos is None:
        return None
    try:
        interactive = parser.parse_interactive(text[:pos])
        interactive.exhaust_lexer()
        return set(interactive.accepts())
    except UnexpectedInput:
        return None


def _code(text: str) -> str:
    """`text` with every comment blanked: same length, so offsets, lines and columns hold, and
    a word in a comment is never taken for code."""
    return re.sub(r"#[^\n]*", lambda m: " " * len(m.group()), text)


def _position(text: str, offset: int) -> tuple[int, int]:
    """1-based line and column of `offset`."""
    return text.count("\n", 0, offset) + 1, offset - (text.rfind("\n", 0, offset) + 1) + 1


def _word_before(text: str, tok: Token) -> tuple[str, int, int] | None:
    """The word of code just before `tok` and its 1-based line and column, if any."""
    if tok.start_pos is None:
        return None
    match = re.search(r"([A-Za-z_]\w*)\s*$", _code(text[: tok.start_pos]))
    if match is None:
        return None
    return match.group(1), *_position(text, match.start(1))


def _keywords(parser: Lark) -> frozenset[str]:
    """Every keyword of the grammar (`task`, `learn`, `until`, ...) and the rule keywords."""
    words = {t.pattern.value for t in parser.terminals
             if isinstance(t.pattern, PatternStr) and t.pattern.value.isidentifier()}
    return frozenset(words | ast.RULE_KEYWORDS)


def _is_keyword(word: str, parser: Lark) -> bool:
    return word in _keywords(parser) or word.upper() in ast.RULE_KEYWORDS


def _comma_before(text: str, tok: Token, parser: Lark) -> Diagnostic | None:
    """A line that ends in ',' takes the first word of the next line for the list's next item;
    when that word is a keyword (`using A,` then `until ...`), the mistake is the ',' and the
    parser only trips on the word after it. (path is filled in by the caller.)"""
    head = _code(text[: tok.start_pos or 0])
    comma = head.rfind(",")
    match = re.compile(r",(\s*)([A-Za-z_]\w*)").match(head, comma) if comma >= 0 else None
    if (match is None or "\n" not in match.group(1) or not _is_keyword(match.group(2), parser)
            or head.count("\n", match.end()) > 1):  # the parser trips soon after the word
        return None
    word_line = _position(text, match.start(2))[0]
    return Diagnostic("", *_position(text, match.start()), "the item after ',' is missing",
                      f"'{match.group(2)}' on line {word_line} was read as that item: remove the "
                      "',', or write the missing item after it")


def _short_rule(text: str, tok: Token, parser: Lark) -> Diagnostic | None:
    """A rule with fewer than two names after THEN takes the next line's first words for them
    (`THEN MoveZ` then `IF ...` or `learn ...`); the mistake is at that THEN."""
    head = _code(text[: tok.start_pos or 0])
    thens = list(re.finditer(r"(?<!\w)THEN(?!\w)", head, re.I))
    if not thens:
        return None
    then = thens[-1]  # the rule the unexpected token is in
    rest = head[then.end():]
    if re.fullmatch(r"(\s+[A-Za-z_]\w*){1,3}\s*", rest) is None or "\n" not in rest:
        return None  # not the names of one rule's THEN part, spread over lines
    same_line, later = rest.split("\n", 1)
    names = [w for w in same_line.split() if w.upper() != "IS"]
    if len(names) >= 2 or not later.split() or not _is_keyword(later.split()[0], parser):
        return None  # the rule was whole on its line, or the next line's word is a plain name
    swallowed = later.split()[0]
    outputs = re.findall(r"(?<!\w)controller\s+[A-Za-z_]\w*\s*:\s*([A-Za-z_]\w*)",
                         head[: then.start()])
    output = outputs[-1] if outputs else None
    if not names:
        message = "the rule ends at THEN: write its output and singleton after it"
    elif output is None:
        message = "the rule needs an output and a singleton after THEN"
    elif names[0] == output:
        message = f"the rule has no singleton after 'THEN {output}'"
    else:
        message = f"the rule has no output after THEN: write 'THEN {output} {names[0]}'"
    word_line = _position(text, then.end() + len(same_line) + 1 + later.index(swallowed))[0]
    return Diagnostic("", *_position(text, then.start()), message,
                      f"'{swallowed}' on line {word_line} was read as part of it")


# What the parser may still want when a line stopped short of it: pieces that go at the end of
# the line they complete, never at the start of the next line (every construct starts with a
# keyword, and none of these is one).
LINE_END_PIECES = frozenset({"']'", "')'", "':'", "','", "'='", "'|'", "'IS'", "a number",
                             "'in'", "'from'", "'within'", "'on'", "'every'", "'margin'",
                             "'settled'", "'rule'"})


def _line_ends_early(text: str, tok: Token, accepts: set[str] | frozenset[str],
                     parser: Lark) -> Diagnostic | None:
    """A line that stops before its last piece (`in [-10 N, 10 N` without ']', an output
    without `in mm`, a stage without ':') makes the parser trip on the first word of the next
    line, which is fine: the mistake is where the short line ends. (path is filled in by the
    caller.)"""
    if tok.start_pos is None or tok.line is None:
        return None
    start = text.rfind("\n", 0, tok.start_pos) + 1
    if text[start: tok.start_pos].strip() or not accepts:
        return None  # the word does not start its line
    wanted = {_describe(n, parser) for n in accepts}
    if not wanted <= LINE_END_PIECES:
        return None  # the line before may have been complete
    head = _code(text[:start]).rstrip()
    if not head:
        return None
    shown = sorted(wanted)
    what = shown[0] if len(shown) == 1 else ", ".join(shown[:-1]) + " or " + shown[-1]
    line, column = _position(text, len(head))
    return Diagnostic("", line, column, f"{what} is missing at the end of this line",
                      f"the line ends there, and {_token_text(tok)} on line {tok.line} cannot "
                      "continue it")


def _offset(text: str, line: int, column: int) -> int:
    """The offset of 1-based `line` and `column` (lines counted at newlines, as the parser)."""
    return sum(len(ln) + 1 for ln in text.split("\n")[: line - 1]) + column - 1


def _keyword_taken(text: str, before: tuple[str, int, int] | None,
                   parser: Lark) -> Diagnostic | None:
    """A line that stops short of its name or unit (`scenario`, `task`, `from`, `using`, `as`,
    `in` with nothing after them) takes the keyword that starts the next line for it, and the
    parser trips on the word after that keyword: the mistake is where the short line ends.
    (path is filled in by the caller.)"""
    if before is None:
        return None
    word, line, column = before
    if text.split("\n")[line - 1][: column - 1].strip() or not _is_keyword(word, parser):
        return None  # not the first word of its line, or a plain name
    start = _offset(text, line, column)
    accepts = _accepts_before(text, start, parser)
    terminal = _terminal_of(word.upper() if word.upper() in ast.RULE_KEYWORDS else word, parser)
    wanted = [w for w in ("NAME", "UNIT") if accepts and w in accepts]
    if not wanted or terminal in (accepts or ()):
        return None  # the keyword was read as itself
    prev = re.search(r"(\S+)\s*$", _code(text[:start]))
    if prev is None:
        return None
    what = "unit" if wanted == ["UNIT"] else "name"
    return Diagnostic("", *_position(text, prev.start(1)),
                      f"a {what} is missing after '{prev.group(1)}'",
                      f"'{word}' on line {line} was read as that {what}")


def _keyword_name_before(text: str, before: tuple[str, int, int] | None) -> str | None:
    """The last word of the previous line when it is a rule keyword and `before`, the word
    just before the unexpected token, starts its own line: `THEN M Is` then `IF E ...` reads
    `Is` as the optional IS and the next line's first word as the singleton."""
    if before is None:
        return None
    _word, line, column = before
    lines = text.split("\n")
    if line < 2 or line > len(lines) or lines[line - 1][: column - 1].strip():
        return None  # not the first word of its line
    code = lines[line - 2].split("#", 1)[0].split()
    if code and code[-1].upper() in ast.RULE_KEYWORDS:
        return code[-1]
    return None


def _declared(text: str, word: str) -> bool:
    """Whether `word` is declared as a singleton (`Is = 0 mm`) or named in a `terms` list."""
    code, name = _code(text), re.escape(word)
    return (re.search(rf"(?<!\w){name}\s*=", code) is not None
            or re.search(rf"(?<!\w)terms\s[^\n]*(?<!\w){name}(?!\w)", code) is not None)


GUARD_WORDS = frozenset({"until", "fail", "terminate", "and"})  # a guard line starts so


def _first_word(text: str, line: int) -> str:
    """The first word of 1-based `line`, lower case ('' past the end or on a blank line)."""
    lines = text.split("\n")
    words = lines[line - 1].split("#", 1)[0].split() if 0 < line <= len(lines) else []
    return words[0].lower() if words else ""


def _dangling_and(text: str, before: tuple[str, int, int] | None) -> tuple[int, int] | None:
    """Line and column of an `and` that ends a guard line with nothing after it: the next
    line's first word was then read as the missing condition's signal."""
    if before is None or _keyword_name_before(text, before) is None:
        return None
    line = before[1] - 1
    if _first_word(text, line) not in GUARD_WORDS:
        return None  # a rule's AND (its own hint)
    code = text.split("\n")[line - 1].split("#", 1)[0].rstrip()
    if code.split()[-1].lower() != "and":
        return None
    return line, len(code) - 2  # the column of its 'a'


def _axis_read_as_unit(text: str, tok: Token) -> tuple[str, str] | None:
    """(number, axis) when a number follows `NUMBER x|y|z`: the axis became the first number's
    unit, because a unit or a comma was left out (`by x 60 y 20 mm`)."""
    if tok.type != "NUMBER" or tok.start_pos is None:
        return None
    match = re.search(r"(?<![\w.])(-?\d[\d.eE+-]*)\s+([xyz])\s*$", _code(text[: tok.start_pos]))
    return (match.group(1), match.group(2)) if match else None


_BARE = r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?"
COUNTS = ("repeat", "granularity", "order", "window", "every")  # words a plain count follows


def _misplaced_value(text: str, tok: Token, accepts: set[str] | frozenset[str],
                     parser: Lark) -> str:
    """The hint for a value or unit where the grammar has none: a unit after a universe's
    ']' (`[-10, 10] N`), a unit after a count (`repeat 6 s`), a number after a rule's THEN
    (`THEN MoveZ 0 mm`), a second learn clause, a list item without its comma (`terms A B`);
    '' for anything else."""
    head = _code(text[: tok.start_pos or 0])
    word = str(tok)
    universe = re.search(rf"\[\s*({_BARE})\s*,\s*({_BARE})\s*\]\s*$", head)
    if universe is not None and tok.type != "NUMBER":
        lo, hi = universe.groups()
        return (f"each end of the universe takes its unit inside the brackets: "
                f"'[{lo} {word}, {hi} {word}]'")
    count = re.search(rf"(?<!\w)({'|'.join(COUNTS)})\s+{_BARE}\s*$", head)
    if (count is not None and re.fullmatch(r"[A-Za-z]{1,4}", word)
            and not _near_keyword(word, accepts, parser)):
        return f"'{count.group(1)}' takes a plain count, without a unit"
    then = re.search(r"(?<!\w)THEN\s+([A-Za-z_]\w*)(?:\s+IS)?\s*$", head, re.I)
    if then is not None and tok.type == "NUMBER":
        out = then.group(1)
        return (f"a rule names one of {out}'s singletons, not a value: declare it after "
                "'singletons' (e.g. 'Stay = 0 mm')")
    if word == "learn" and _terminal_of("rate", parser) in accepts:
        return "a controller has one learn clause: give all its options there"
    header = re.search(r"(?<!\w)(task|sequence|skill|scenario|main)\s+[A-Za-z_]\w*\s*$"
                       r"|(?<!\w)(curriculum)\s*$", head)
    if word == ":" and header is not None:
        return (f"'{header.group(1) or header.group(2)}' takes no ':' (only input, output, "
                "controller and stage have one): remove it")
    same_line = "\n" not in head[len(head.rstrip()):]
    if (tok.type in ("NAME", "NUMBER") and same_line and _terminal_of(",", parser) in accepts
            and not _near_keyword(word, accepts, parser)):
        return f"expected ',' before {word!r}: the items of a list are separated by commas"
    return ""


def _terminal_of(keyword: str, parser: Lark) -> str:
    """The name of the grammar's terminal for `keyword` (`rate` -> 'RATE')."""
    return next((t.name for t in parser.terminals if isinstance(t.pattern, PatternStr)
                 and t.pattern.value == keyword), keyword)


def _token_text(tok: Token) -> str:
    if tok.type == "$END":
        return "end of file"
    text = str(tok)
    return repr(text if len(text) <= 30 else text[:27] + "...")


def _syntax_diagnostic(err: UnexpectedInput, path: str, parser: Lark) -> Diagnostic:
    text = err.__dict__.get("_source_text", "")
    if isinstance(err, UnexpectedCharacters):
        return _unexpected_character(err, text, path, parser)
    if isinstance(err, UnexpectedToken):
        return _unexpected_token(err, text, path, parser)
    line, column = max(err.line, 1), max(err.column, 1)
    if isinstance(err, UnexpectedEOF):
        return Diagnostic(path, line, column, "unexpected end of file",
                          expected_words(set(err.expected), parser))
    return Diagnostic(path, line, column, "syntax error")


def _unexpected_character(err: UnexpectedCharacters, text: str, path: str,
                          parser: Lark) -> Diagnostic:
    """A character no token starts with; non-ASCII letters and typeset look-alikes say so."""
    char = err.char
    shown = repr(char) if char.isprintable() else f"U+{ord(char):04X}"
    accepts = _accepts_before(text, err.pos_in_stream, parser)
    if accepts is None:  # fall back on the lexer's view (it always includes NAME)
        accepts = set(err.allowed or ()) - ({"NAME"} if len(err.allowed or ()) > 1 else set())
    note = expected_words(accepts, parser)
    if not char.isascii() and ("a" + char).isidentifier():  # `Förce`, `µm`
        note = f"names and units are ASCII (letters, digits, '_'): {shown} cannot be in one"
    if char in LOOKALIKES:  # pasted from typeset text: `−10 N`, `N·m`
        note = f"{shown} (U+{ord(char):04X}) is not ASCII: write {LOOKALIKES[char]!r}"
    return Diagnostic(path, max(err.line, 1), max(err.column, 1),
                      f"unexpected character {shown}", note)


def _unexpected_token(err: UnexpectedToken, text: str, path: str, parser: Lark) -> Diagnostic:
    """A token the grammar does not take there. The parser trips where the mistake shows, which
    is often a line after it: the checks below put the caret at the mistake itself."""
    tok = err.token
    line, column = max(err.line, 1), max(err.column, 1)
    # `accepts` simulates the pending reductions, so it is exact where `expected` is not
    accepts = getattr(err, "accepts", None) or err.expected
    note = expected_words(accepts, parser)
    before = _word_before(text, tok)
    if before is not None and before[0].lower() in ABSENT:
        # `IS very Neg` reads `very` as the term; the mistake is the hedge before `Neg`
        word, line, column = before
        return Diagnostic(path, line, column, f"unexpected '{word}'", ABSENT[word.lower()])
    dangling = _dangling_and(text, before)
    if dangling is not None:
        return Diagnostic(path, *dangling, "the condition after 'and' is missing",
                          "write the condition after 'and', or remove the 'and'")
    if tok.type == "$END":
        lines = err.__dict__.get("_source_lines") or []
        line, column = max(len(lines), 1), (len(lines[-1]) + 1 if lines else 1)
        return Diagnostic(path, line, column, "unexpected end of file", note)
    message = f"unexpected {_token_text(tok)}{_near_keyword(str(tok), accepts, parser)}"
    note = ABSENT.get(str(tok).lower(), note)
    if str(tok).lower() == "or" and _first_word(text, tok.line or 0) in GUARD_WORDS:
        message = "unexpected 'or'"
        note = ("a guard has no 'or': write each alternative as a guard of its own "
                "(two 'until' lines end the phase on either)")
    swallowed = _keyword_name_before(text, before)
    # the line before is unfinished and took a keyword of this one for a name; unless it ends
    # with a name declared like a rule keyword (`Is = 0 mm`), which is that
    unfinished = (None if swallowed is not None and _declared(text, swallowed)
                  else _comma_before(text, tok, parser) or _short_rule(text, tok, parser))
    if unfinished is None and swallowed is None:
        unfinished = (_keyword_taken(text, before, parser)
                      or _line_ends_early(text, tok, accepts, parser))
    if unfinished is not None:
        return dataclasses.replace(unfinished, path=path)
    if swallowed is not None:
        note = (f"'{before[0]}' was read as a name of the line before, which ends with "
                f"'{swallowed}': a term or singleton named like a rule keyword (If, "
                "And, Then, Is) must be renamed")
    axis = _axis_read_as_unit(text, tok)
    if axis is not None:
        number, name = axis
        note = (f"'{name}' was read as the unit of {number}: a unit is missing after "
                f"{number}, or a comma before {name} (e.g. 'by x {number} mm, {name} "
                f"{tok} mm')")
    else:
        note = _misplaced_value(text, tok, accepts, parser) or note
    return Diagnostic(path, line, column, message, note)


def decode(data: bytes, path: str) -> str:
    """UTF-8 text, or a SkillErrors pointing at the first byte that is not UTF-8 (or, for a
    UTF-16 file, saying so: its NUL bytes are valid UTF-8 and would echo as blanks)."""
    utf16 = data.startswith((b"\xff\xfe", b"\xfe\xff")) or b"\x00" in data[:200]
    if utf16 and b"\x00" in data:
        line, column = _byte_position(data, data.index(b"\x00"))
        raise SkillErrors(
            [Diagnostic(path, line, column, "the file is not UTF-8 text (it has NUL bytes; "
                        "UTF-16?)", "save it as UTF-8")],
            data.replace(b"\x00", b"").decode("utf-8", errors="replace"),
        )
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line, column = _byte_position(data, exc.start)
        byte = data[exc.start]
        raise SkillErrors(
            [Diagnostic(path, line, column, f"the file is not UTF-8 text (byte 0x{byte:02x})")],
            data.decode("utf-8", errors="replace"),
        ) from None


def _byte_position(data: bytes, at: int) -> tuple[int, int]:
    """1-based line and column of byte `at`."""
    head = data[:at]
    return head.count(b"\n") + 1, at - (head.rfind(b"\n") + 1) + 1


def _comments(text: str) -> tuple[ast.Comment, ...]:
    """Every `#` comment: the language has no strings, so each '#' starts one."""
    found = []
    for number, line in enumerate(text.split("\n"), start=1):
        column = line.find("#")
        if column >= 0:
            found.append(ast.Comment(line[column:].rstrip(), number, column + 1))
    return tuple(found)


def parse(text: str | bytes, path: str = "<string>") -> ast.SkillFile:
    """Parse a whole .skill file; raises SkillErrors (one syntax error) on bad input."""
    if isinstance(text, bytes):
        text = decode(text, path)
    text = text.removeprefix("\ufeff")  # a byte-order mark some editors write is not content
    if "\r" in text and "\n" not in text:  # classic Mac OS line ends: a lone CR ends each line
        text = text.replace("\r", "\n")
    parser = _lark()
    try:
        tree = parser.parse(text)
    except UnexpectedInput as err:
        err.__dict__["_source_lines"] = text.splitlines()
        err.__dict__["_source_text"] = text
        raise SkillErrors([_syntax_diagnostic(err, path, parser)], text) from None
    items = ToAst().transform(tree)
    return ast.SkillFile(path, text, tuple(items), _comments(text))
