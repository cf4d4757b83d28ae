#!/bin/busybox sh
# /init of zswarm's hardware-in-the-loop VM (deploy/hil/vm.py builds the initramfs around it).
# Loads the modules listed in /modules (virtio, 9p, CAN, vcan), mounts the host's root read-only over
# virtio-9p (and the folders its tmpfs on /tmp and /run would hide, read-only, at their own paths) and the
# run's folder read-write at its own path, brings up loopback and the user-mode NIC, runs the run folder's
# guest.sh in a chroot of the host's root, prints its exit status and powers off.
/bin/busybox --install -s /bin
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
say() { echo "zswarm-vm: $*" > /dev/console; }
for m in $(cat /modules); do insmod "$m" || say "insmod $m failed"; done
arg() { sed -n "s/.*zswarm\.$1=\([^ ]*\).*/\1/p" /proc/cmdline; }
share=$(arg share)
mkdir -p /host
opts=trans=virtio,version=9p2000.L,msize=512000
if ! mount -t 9p -o "$opts,ro,cache=loose" host /host; then
  say "exit 125 (cannot mount the host's root over 9p)"; poweroff -f
fi
mount -t proc proc /host/proc
mount -t sysfs sys /host/sys
mount -t devtmpfs dev /host/dev
mkdir -p /host/dev/shm /host/dev/pts
mount -t tmpfs shm /host/dev/shm
mount -t devpts pts /host/dev/pts
mount -t tmpfs tmp /host/tmp
mount -t tmpfs run /host/run
k=0  # host folders the tmpfs would hide (a checkout under /tmp): read-only at their own paths
for folder in $(arg keep | tr , ' '); do
  mkdir -p "/host$folder"
  if ! mount -t 9p -o "$opts,ro,cache=loose" "keep$k" "/host$folder"; then
    say "exit 125 (cannot mount $folder)"; poweroff -f
  fi
  k=$((k + 1))
done
mkdir -p "/host$share" 2>/dev/null  # under /tmp or /run: in the fresh tmpfs
if ! mount -t 9p -o "$opts" share "/host$share"; then
  say "exit 125 (cannot mount the run folder $share)"; poweroff -f
fi
ip link set lo up
if ip link set eth0 up 2>/dev/null; then
  ip addr add "$(arg address)/24" dev eth0
fi
say "up in $(cut -d' ' -f1 /proc/uptime) s"
chroot /host /bin/sh "$share/guest.sh" > /dev/console 2>&1
rc=$?
echo "$rc" > "/host$share/guest.exit"
sync
say "exit $rc"
poweroff -f
