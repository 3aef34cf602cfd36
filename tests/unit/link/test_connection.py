"""Connection strings: pymavlink's forms (and MAVSDK's udpin:// spelling) accepted, typos refused."""

import pytest

from companion.link.connection import LinkError, parse_connection


@pytest.mark.parametrize(
    "text, device, baud",
    [
        ("udpin:0.0.0.0:14540", "udpin:0.0.0.0:14540", 0),
        ("udpin://0.0.0.0:14541", "udpin:0.0.0.0:14541", 0),
        ("udpout:127.0.0.1:14580", "udpout:127.0.0.1:14580", 0),
        ("tcp:127.0.0.1:5760", "tcp:127.0.0.1:5760", 0),
        ("/dev/ttyACM0,921600", "/dev/ttyACM0", 921600),
    ],
)
def test_valid(text, device, baud):
    spec = parse_connection(text)
    assert spec.device == device and spec.baud == baud


@pytest.mark.parametrize("text", ["garbage", "udpin:0.0.0.0", "udp:host:99999", "foo:1.2.3.4:14540", "14540"])
def test_invalid_names_the_string(text):
    with pytest.raises(LinkError) as err:
        parse_connection(text)
    assert text.split(":")[0] in str(err.value) or "range" in str(err.value)
