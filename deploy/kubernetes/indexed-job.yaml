# One night of a fleet's archive as a Kubernetes Indexed Job: one pod per unit of work
# (a recording, or a device=<id>/date=<day>/ folder), one `gyrofuse run` per pod.
#
#   gyrofuse plan /archive --out /results            # one line per unit
#   gyrofuse plan /archive --out /results | wc -l    # -> completions and parallelism
#
# Each pod lists the same units (the order is fixed by the archive's paths: plan a closed
# archive, such as yesterday's, since a recording added shifts the lines after it) and
# runs the one at line JOB_COMPLETION_INDEX + 1. Fields are tab-separated (paths with
# tabs are not supported). A unit already done finds its outputs up to date
# and exits at once, so re-applying the Job after a failed night redoes only the missing
# units. Outputs are written to a hidden temporary folder and renamed when complete; a
# killed pod leaves nothing that looks complete.
#
# The image is the one ./Containerfile builds (its default target, Debian slim with the
# binary: the script below needs /bin/sh, sed and cut). Build and push it to a registry
# the cluster pulls from, and name it here in place of registry.example.com:
#
#   podman build -t registry.example.com/gyrofuse:0.1.0 .     # or docker build -f Containerfile
#   podman push registry.example.com/gyrofuse:0.1.0
#
# .ci/image runs this script, as written here, inside an image of the same binary.
apiVersion: batch/v1
kind: Job
metadata:
  name: gyrofuse-night
spec:
  completionMode: Indexed
  completions: 20            # the number of lines `gyrofuse plan` prints
  parallelism: 4
  backoffLimitPerIndex: 2    # retry a failed unit, not the whole night
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: gyrofuse
          image: registry.example.com/gyrofuse:0.1.0   # ./Containerfile's image, pushed (above)
          resources:
            requests: { cpu: "2", memory: 256Mi }
            limits: { memory: 512Mi }
          command: ["/bin/sh", "-c"]
          args:
            - |
              set -eu
              plan=$(gyrofuse plan /archive --out /results)   # a failed plan stops here
              line=$(printf '%s\n' "$plan" | sed -n "$((JOB_COMPLETION_INDEX + 1))p")
              [ -n "$line" ] || { echo "no unit $JOB_COMPLETION_INDEX" >&2; exit 2; }
              input=$(printf '%s\n' "$line" | cut -f4)
              out=$(printf '%s\n' "$line" | cut -f5)
              exec gyrofuse run "$input" --out "$out" --quiet
          volumeMounts:
            - { name: archive, mountPath: /archive, readOnly: true }
            - { name: results, mountPath: /results }
      volumes:
        - name: archive
          persistentVolumeClaim: { claimName: fleet-archive, readOnly: true }
        - name: results
          persistentVolumeClaim: { claimName: fleet-results }
