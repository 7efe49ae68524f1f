"""Independent check of a heliwind MCAP file: read every message with the Python `mcap` package
and validate it against its channel's JSON Schema. Prints `OK <messages> <channels>`; exits 1 on
the first problem."""
import json
import sys

import jsonschema
from mcap.reader import make_reader


def main(path: str) -> int:
    validators = {}
    count = 0
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None:
            print(f"{path}: no summary")
            return 1
        for schema, channel, message in reader.iter_messages():
            if schema is None or schema.encoding != "jsonschema" or channel.message_encoding != "json":
                print(f"{path}: {channel.topic}: not json/jsonschema")
                return 1
            if schema.id not in validators:
                doc = json.loads(schema.data)
                jsonschema.Draft202012Validator.check_schema(doc)
                validators[schema.id] = jsonschema.Draft202012Validator(doc)
            data = json.loads(message.data)
            errors = list(validators[schema.id].iter_errors(data))
            if errors:
                print(f"{path}: {channel.topic} message {message.sequence}: {errors[0].message}")
                return 1
            if message.log_time != data["t_ns"]:
                print(f"{path}: {channel.topic}: log_time {message.log_time} != t_ns {data['t_ns']}")
                return 1
            count += 1
    stats = summary.statistics
    if stats is not None and stats.message_count != count:
        print(f"{path}: statistics say {stats.message_count} messages, read {count}")
        return 1
    print(f"OK {count} {len(summary.channels)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
