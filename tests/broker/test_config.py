"""The Zenoh configurations of the service, the JSON5 reader and the deploy files."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import zenoh

from broker import config, json5
from broker.broker import BrokerConf, settings_of
from swarmtree.errors import ConfigError

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"

GOOD_ENDPOINTS = [
    "tcp/127.0.0.1:7447",
    "tcp/127.0.0.1:0",
    "tcp/localhost:7447",
    "tcp/broker.example.org:7447",
    "tls/[::1]:7447",
    "udp/0.0.0.0:65535",
    "quic/10.0.0.1:7447",
    "tcp/192.168.0.1:7447#iface=eth0",
]
BAD_ENDPOINTS = [
    "",
    "127.0.0.1:7447",
    "tcp/127.0.0.1",
    "tcp/:7447",
    "tcp/127.0.0.1:65536",
    "tcp/127.0.0.1:port",
    "ws/127.0.0.1:7447",
    "TCP/127.0.0.1:7447",
    "tcp//127.0.0.1:7447",
    "tcp/127.0.0.1:7447 ",
    "tcp/-bad-.host:7447",
]


@pytest.mark.parametrize("endpoint", GOOD_ENDPOINTS)
def test_good_endpoints(endpoint: str) -> None:
    assert config.check_endpoint(endpoint) == endpoint


@pytest.mark.parametrize("endpoint", BAD_ENDPOINTS)
def test_bad_endpoints_name_the_valid_forms(endpoint: str) -> None:
    with pytest.raises(ConfigError, match=r"is not an endpoint: use PROTOCOL/HOST:PORT"):
        config.check_endpoint(endpoint)


def test_port_0_is_only_for_listening() -> None:
    config.router_settings(["tcp/127.0.0.1:0"])
    with pytest.raises(ConfigError, match="cannot connect to port 0"):
        config.client_settings(["tcp/127.0.0.1:0"])


@pytest.mark.parametrize(
    "arguments",
    [
        {"listen": []},
        {"listen": "tcp/127.0.0.1:7447"},  # a string, not a list of them
        {"lease_ms": 0},
        {"lease_ms": -1},
        {"lease_ms": True},
        {"max_message_size": 0},
        {"max_message_size": 1.5},
    ],
)
def test_router_settings_refuse(arguments: dict[str, Any]) -> None:
    with pytest.raises(ConfigError):
        config.router_settings(**arguments)
    with pytest.raises(ConfigError):
        BrokerConf(**arguments)


def _read(conf: zenoh.Config, key: str) -> Any:
    return json.loads(conf.get_json(key))


def test_zenoh_reads_back_what_the_router_config_says() -> None:
    conf = config.router_config(["tcp/127.0.0.1:0"], lease_ms=1500, max_message_size=1 << 20)
    assert _read(conf, "mode") == "router"
    assert _read(conf, "listen/endpoints") == ["tcp/127.0.0.1:0"]
    assert _read(conf, "listen/timeout_ms") == 0
    assert _read(conf, "listen/exit_on_failure") is True
    assert _read(conf, "scouting/multicast/enabled") is False
    assert _read(conf, "scouting/gossip/enabled") is False
    assert _read(conf, "transport/link/tx/lease") == 1500
    assert _read(conf, "transport/link/rx/max_message_size") == 1 << 20
    assert _read(conf, "transport/shared_memory/enabled") is False
    assert _read(conf, "adminspace") == {
        "enabled": True,
        "permissions": {"read": True, "write": False},
    }


def test_zenoh_reads_back_what_the_client_config_says() -> None:
    conf = config.client_config(["tcp/127.0.0.1:7448"])
    assert _read(conf, "mode") == "client"
    assert _read(conf, "connect/endpoints") == ["tcp/127.0.0.1:7448"]
    assert _read(conf, "scouting/multicast/enabled") is False
    assert _read(conf, "transport/link/tx/lease") == config.DEFAULT_LEASE_MS == 2000
    assert _read(conf, "transport/link/rx/max_message_size") == 256 * 2**20


def test_extra_settings_are_laid_over_and_checked_by_zenoh() -> None:
    extra = {"transport": {"link": {"tx": {"lease": 5000}}}}
    settings = config.client_settings(extra=extra)
    assert settings["transport"]["link"]["tx"] == {"lease": 5000}
    assert settings["transport"]["link"]["rx"]["max_message_size"] == 256 * 2**20
    with pytest.raises(ConfigError, match="unknown field `no_such_key`"):
        config.client_config(extra={"no_such_key": 1})


def test_merge_does_not_modify_its_inputs() -> None:
    base = {"a": {"b": [1]}}
    override = {"a": {"c": 2}}
    merged = config.merge(base, override)
    merged["a"]["b"].append(3)
    assert base == {"a": {"b": [1]}}
    assert override == {"a": {"c": 2}}


def test_a_config_file_wins_over_the_built_settings(tmp_path: Path) -> None:
    path = tmp_path / "router.json5"
    path.write_text(
        "// a user's file\n{transport: {link: {tx: {lease: 10000,},},}, /* back to default */}\n"
    )
    settings = settings_of(BrokerConf(listen=("tcp/127.0.0.1:0",), config_file=path))
    assert settings["transport"]["link"]["tx"]["lease"] == 10000
    assert settings["listen"]["endpoints"] == ["tcp/127.0.0.1:0"]


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("{transport: ", "not JSON5"),
        ("[1, 2]", "is a JSON5 object"),
        ("{transport: {link: {tx: {lease: 'long'}}}}", "Zenoh rejects the configuration"),
        ("{mode: 'peer'}", "the broker runs only as 'router'"),
    ],
)
def test_a_bad_config_file_is_refused_naming_the_file(tmp_path: Path, text: str, says: str) -> None:
    path = tmp_path / "bad.json5"
    path.write_text(text)
    with pytest.raises(ConfigError, match=says) as caught:
        settings_of(BrokerConf(config_file=path))
    assert str(path) in str(caught.value)


def test_a_missing_config_file_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read the Zenoh configuration"):
        settings_of(BrokerConf(config_file=tmp_path / "absent.json5"))


JSON5_CASES = [
    ("{a: 1}", {"a": 1}),
    ("{'a': 'x'}", {"a": "x"}),
    ('{"a": "x"}', {"a": "x"}),
    ("{a: [1, 2,],}", {"a": [1, 2]}),
    ("// c\n{a: /* c */ 1} // c", {"a": 1}),
    ("{a: 'http://x'}", {"a": "http://x"}),
    ('{a: "/* not a comment */"}', {"a": "/* not a comment */"}),
    ("{a: 0x1F, b: +2, c: .5, d: 5., e: -1e3}", {"a": 31, "b": 2, "c": 0.5, "d": 5.0, "e": -1e3}),
    ("{a: 'it\\'s \"q\"'}", {"a": 'it\'s "q"'}),
    ("{a: true, b: false, c: null}", {"a": True, "b": False, "c": None}),
    ("{$a_1: 1}", {"$a_1": 1}),
]


@pytest.mark.parametrize(("text", "expected"), JSON5_CASES)
def test_json5_reader(text: str, expected: Any) -> None:
    assert json5.loads(text) == expected


@pytest.mark.parametrize("text", ["{a: 1", "{a: @}", "{a: 'unterminated}", "{a b}"])
def test_json5_reader_refuses(text: str) -> None:
    with pytest.raises(ConfigError, match="not JSON5"):
        json5.loads(text)


@pytest.mark.parametrize(
    ("name", "built"),
    [("router.json5", config.router_settings()), ("robot.json5", config.client_settings())],
)
def test_the_deploy_files_parse_and_say_what_the_code_builds(
    name: str, built: dict[str, Any]
) -> None:
    path = DEPLOY / name
    conf = zenoh.Config.from_file(path)  # Zenoh's own JSON5 parser accepts the file
    ours = json5.loads(path.read_text())
    assert ours == built
    # Zenoh and our reader agree on every setting in the file.
    assert json.loads(str(conf)) == json.loads(str(config.to_config(ours)))
