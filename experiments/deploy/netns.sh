#!/usr/bin/env bash
# Machines of a deployment as Linux network namespaces on one switch (needs root and iproute2).
#
#   netns.sh up PREFIX [MACHINES]     make PREFIX-sw (the switch: a bridge), PREFIX-c (the
#                                     coordinator, 198.18.0.100) and PREFIX-m1 .. PREFIX-mK
#                                     (K = MACHINES, default 3; machine k is 198.18.0.k)
#   netns.sh limit PREFIX RATE        a token-bucket limit (tc tbf) of RATE (tc units: 2mbit,
#                                     500kbit) on both ends of every link, so both directions
#   netns.sh unlimit PREFIX           take the limits off
#   netns.sh show PREFIX              addresses, routes and the qdiscs' counters
#   netns.sh down PREFIX              kill what runs in them and delete them (never fails)
#
# Each namespace has its loopback and one veth interface, eth0, whose other end is a port
# of the bridge br0 in PREFIX-sw; nothing is made or changed in the namespace this runs in.
# The addresses are from 198.18.0.0/24 (RFC 2544, reserved for benchmarking), IPv4 only
# (IPv6 is off in the namespaces), and there is no route beyond that subnet: no default
# route, no way out.
set -euo pipefail

SUBNET=198.18.0
COORDINATOR=100

die() { echo "netns.sh: $*" >&2; exit 2; }

hosts() {  # PREFIX MACHINES -> "name address" lines
    echo "c $COORDINATOR"
    for ((k = 1; k <= $2; k++)); do echo "m$k $k"; done
}

namespaces() {  # every namespace named PREFIX-*, from the list ip keeps
    ip netns list | awk '{print $1}' | grep -E "^$1-(sw|c|m[0-9]+)$" || true
}

v4only() {  # no IPv6 (so no link-local addresses) on the interfaces made in namespace $1
    ip netns exec "$1" sysctl -qw net.ipv6.conf.all.disable_ipv6=1 net.ipv6.conf.default.disable_ipv6=1
}

up() {
    local prefix=$1 machines=$2
    [[ $machines =~ ^[0-9]+$ ]] && ((machines >= 1 && machines < COORDINATOR)) \
        || die "MACHINES must be 1 to $((COORDINATOR - 1)), got '$machines'"
    [[ -z $(namespaces "$prefix") ]] || die "namespaces $prefix-* exist already (netns.sh down $prefix)"
    trap 'down "$prefix"' ERR  # half made: undo it all
    ip netns add "$prefix-sw"
    v4only "$prefix-sw"
    ip -n "$prefix-sw" link set lo up
    ip -n "$prefix-sw" link add br0 type bridge
    ip -n "$prefix-sw" link set br0 up
    while read -r name addr; do
        ip netns add "$prefix-$name"
        v4only "$prefix-$name"
        ip -n "$prefix-$name" link set lo up
        ip -n "$prefix-sw" link add "$name" type veth peer name eth0 netns "$prefix-$name"
        ip -n "$prefix-sw" link set "$name" master br0 up
        ip -n "$prefix-$name" addr add "$SUBNET.$addr/24" dev eth0
        ip -n "$prefix-$name" link set eth0 up
    done < <(hosts "$prefix" "$machines")
    trap - ERR
}

ends() {  # PREFIX -> "namespace interface" of both ends of every link
    local ns
    for ns in $(namespaces "$1"); do
        [[ $ns == "$1-sw" ]] && continue
        echo "$ns eth0"
        echo "$1-sw ${ns#"$1"-}"
    done
}

limit() {
    local prefix=$1 rate=$2 ns dev
    # burst: two full frames; queue: up to 1 s at RATE, so TCP is slowed, not dropped
    while read -r ns dev; do
        tc -n "$ns" qdisc replace dev "$dev" root tbf rate "$rate" burst 3200 latency 1s
    done < <(ends "$prefix")
}

unlimit() {
    local ns dev
    while read -r ns dev; do
        tc -n "$ns" qdisc del dev "$dev" root 2>/dev/null || true
    done < <(ends "$1")
}

show() {
    local ns
    for ns in $(namespaces "$1"); do
        echo "== $ns"
        ip -n "$ns" -br addr
        ip -n "$ns" route
        tc -n "$ns" -s qdisc show | grep -A2 tbf || true
    done
}

down() {
    local prefix=$1 ns pid
    for ns in $(namespaces "$prefix"); do
        for pid in $(ip netns pids "$ns" 2>/dev/null); do kill -9 "$pid" 2>/dev/null || true; done
        ip netns del "$ns" 2>/dev/null || true
    done
}

[[ $# -ge 2 ]] || die "usage: netns.sh up|limit|unlimit|show|down PREFIX [MACHINES|RATE]"
cmd=$1 prefix=$2
[[ $prefix =~ ^[a-z][a-z0-9]{0,11}$ ]] || die "PREFIX must be 1 to 12 lower-case letters and digits, got '$prefix'"
case $cmd in
    up) up "$prefix" "${3:-3}" ;;
    limit) [[ $# -eq 3 ]] || die "usage: netns.sh limit PREFIX RATE"; limit "$prefix" "$3" ;;
    unlimit) unlimit "$prefix" ;;
    show) show "$prefix" ;;
    down) down "$prefix" ;;
    *) die "unknown command '$cmd' (up, limit, unlimit, show, down)" ;;
esac
