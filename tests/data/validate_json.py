"""Independent check of a JSON document against a published JSON Schema (draft 2020-12), with
the Python `jsonschema` package: `validate_json.py SCHEMA DOCUMENT`. Prints `OK`; exits 1 with
the first problem."""
import json
import sys

import jsonschema


def main(schema_path: str, document_path: str) -> int:
    with open(schema_path, encoding="utf-8") as f:
        schema = json.load(f)
    jsonschema.Draft202012Validator.check_schema(schema)
    with open(document_path, encoding="utf-8") as f:
        document = json.load(f)
    errors = sorted(jsonschema.Draft202012Validator(schema).iter_errors(document), key=str)
    if errors:
        where = "/".join(str(p) for p in errors[0].absolute_path)
        print(f"{document_path}: at {where or 'the top'}: {errors[0].message}")
        return 1
    print("OK")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
