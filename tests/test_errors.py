"""The one-line message helpers of errors.py, which every module words its messages with."""

from cbpp_opt.errors import brief, crash_text, one_line, warn


def test_brief_cuts_the_repr_to_the_limit():
    assert brief([1, 2]) == "[1, 2]"
    text = brief(list(range(100)))
    assert len(text) == 60 and text.endswith("...") and text.startswith("[0, 1, 2")
    assert brief("x" * 100, limit=10) == "'xxxxxx..."


def test_one_line_collapses_whitespace_and_cuts():
    exc = ValueError("line one\n   line two\tend ")
    assert one_line(exc) == "line one line two end"
    assert one_line(exc, 8) == "line one"
    assert one_line(ValueError()) == ""


def test_crash_text_names_the_type_message_and_innermost_frame():
    def inner():
        raise KeyError("k")

    try:
        inner()
    except KeyError as exc:
        text = crash_text(exc)
    line = inner.__code__.co_firstlineno + 1
    assert text == f"KeyError: 'k' (test_errors.py:{line})"
    assert crash_text(RuntimeError("never raised")) == "RuntimeError: never raised"


def test_warn_is_one_line_on_stderr(capsys):
    warn("x is damaged; it is rebuilt")
    out, err = capsys.readouterr()
    assert out == "" and err == "cbpp: warning: x is damaged; it is rebuilt\n"
