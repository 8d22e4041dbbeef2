"""Files: reading every input outside the kernel strictly, and writing outputs safely.

The strict JSON reader (:mod:`.jsonio`: size and depth limits, duplicate keys and non-finite
numbers rejected, one-line errors naming the file and the field) and output paths checked before
any work starts, written atomically (:mod:`.outpaths`).
"""

from verify.files.jsonio import check_input_file, json_depth, parse_json, read_json, read_text
from verify.files.outpaths import atomic_write_text, check_output_dir, check_output_file, temp_path

__all__ = [
    "atomic_write_text",
    "check_input_file",
    "check_output_dir",
    "check_output_file",
    "json_depth",
    "parse_json",
    "read_json",
    "read_text",
    "temp_path",
]
