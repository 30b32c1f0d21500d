# One night of a fleet's archive as an Argo Workflow: a first step lists the units still
# to do (`gyrofuse plan --todo --json`), then one `gyrofuse run` per unit fans out with
# `withParam`. Resubmitting after a failed night lists only the missing units. Argo keeps
# a step's output up to 256 KB: split a very large archive into several workflows (one
# per device=, say).
#
# The image is the one ./Containerfile builds (its default target); build and push it to
# a registry the cluster pulls from, and name it here in place of registry.example.com:
#
#   podman build -t registry.example.com/gyrofuse:0.1.0 .     # or docker build -f Containerfile
#   podman push registry.example.com/gyrofuse:0.1.0
apiVersion: argoproj.io/v1alpha1
kind: Workflow
metadata:
  generateName: gyrofuse-night-
spec:
  entrypoint: night
  parallelism: 4
  volumes:
    - name: archive
      persistentVolumeClaim: { claimName: fleet-archive, readOnly: true }
    - name: results
      persistentVolumeClaim: { claimName: fleet-results }
  templates:
    - name: night
      steps:
        - - name: plan
            template: plan
        - - name: run
            template: run
            arguments:
              parameters:
                - { name: input, value: "{{item.input}}" }
                - { name: out, value: "{{item.out}}" }
            withParam: "{{steps.plan.outputs.result}}"
    - name: plan
      container:
        image: registry.example.com/gyrofuse:0.1.0
        command: [gyrofuse, plan, /archive, --out, /results, --todo, --json]
        volumeMounts:
          - { name: archive, mountPath: /archive, readOnly: true }
          - { name: results, mountPath: /results, readOnly: true }
    - name: run
      inputs:
        parameters:
          - name: input
          - name: out
      retryStrategy: { limit: 2 }
      container:
        image: registry.example.com/gyrofuse:0.1.0
        command: [gyrofuse, run, "{{inputs.parameters.input}}", --out, "{{inputs.parameters.out}}", --quiet]
        resources:
          requests: { cpu: "2", memory: 256Mi }
          limits: { memory: 512Mi }
        volumeMounts:
          - { name: archive, mountPath: /archive, readOnly: true }
          - { name: results, mountPath: /results }
