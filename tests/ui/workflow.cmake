# Editor workflows (tests/ui/workflow_test.cpp): Find Windows Like This (one undo step, the
# user's edits kept), the lattice counts of list and log, the Stage 1 replay after Clean, and
# the editor's ch. 6 results against the engine facade job the CLI runs, the one tool model,
# the Aerial road-evidence selector.
facadelab_ui_test(ui_workflow_test SOURCES workflow_test.cpp
  TESTS findLikeThisBringsBackAMissedRow latticeListAndLogCountTheSameWindows
    replayStage1BuildsTheSourceMapPatchByPatch editorChapter6MatchesTheCliFacadeJob
    everyWorkspaceUsesOneToolModel aerialEvidenceSelectorSetsTheTracer)
